"""Export a trial's clinical outputs: curves CSV, table CSV, C3D with gaitlab's outputs, OpenSim .trc/.mot, PDF.

`gaitlab export TRIAL… --format csv|table-csv|c3d|trc|mot|pdf -o OUT [--normal-set KEY]
[--static STATIC] [--height-m H] [--mass-kg M] [--patient NAME] [--visit LABEL] [--visit-date DATE]`

TRIAL is a walking trial (.c3d or Nexus .csv, processed as `gaitlab process` does) or a processed
gaitlab.trial.v1 document (.json). Several trials are pooled (a visit's cycles). csv: every curve,
one row per % of the gait cycle (mean, SD, cycles per side; the normal band's mean and SD with
--normal-set); table-csv: the spatio-temporal table; c3d: the trial's own C3D with gaitlab's angles,
moments, powers and joint centres added (GL_… points); trc / mot: OpenSim markers / GRF per foot;
pdf: the clinical summary.
"""

from __future__ import annotations

import argparse
import sys

from gaitlab.app.cli.output import write_bytes
from gaitlab.app.cli.process import (
    HIP_METHODS,
    check_input_file,
    check_output_folder,
    load_marker_map,
    one_line_usage_errors,
)
from gaitlab.app.core.version import code_version
from gaitlab.pipeline.exports.pdf_summary import ReportHeader
from gaitlab.pipeline.exports.trial_exports import EXPORT_FORMATS, ProcessOptions, export_bytes
from gaitlab.pipeline.normative.sets import AVAILABLE_SETS, load_normative_set


def add_processing_options(parser: argparse.ArgumentParser) -> None:
    """The `gaitlab process` options a raw trial is processed with, and --normal-set."""
    parser.add_argument("--static", metavar="STATIC", help="static (standing) trial of the subject")
    parser.add_argument(
        "--markers", metavar="MAP.json", help="JSON object canonical name → label in the file"
    )
    parser.add_argument(
        "--hip-method",
        choices=HIP_METHODS,
        default="harrington",
        help="hip joint centre regression (default harrington)",
    )
    parser.add_argument("--height-m", type=float, metavar="H", help="the subject's height in m")
    parser.add_argument("--mass-kg", type=float, metavar="M", help="the subject's mass in kg")
    parser.add_argument(
        "--normal-set",
        metavar="KEY",
        choices=AVAILABLE_SETS,
        help=f"normal band to compare with: {', '.join(AVAILABLE_SETS)} (default: none)",
    )


def register(parser: argparse.ArgumentParser) -> None:
    """`gaitlab export`'s arguments (its one-line help is in gaitlab.app.cli.main.COMMANDS)."""
    parser.description = __doc__.splitlines()[0]
    parser.add_argument(
        "trials",
        nargs="+",
        metavar="TRIAL",
        help="walking trial(s) (.c3d / Nexus .csv) or processed document(s) (.json)",
    )
    parser.add_argument("--format", required=True, choices=EXPORT_FORMATS, help="what to write")
    parser.add_argument("-o", "--output", required=True, metavar="OUT", help="the file to write")
    add_processing_options(parser)
    parser.add_argument("--patient", default="", help="the patient's name for the PDF")
    parser.add_argument("--patient-id", default="", help="the patient's ID for the PDF")
    parser.add_argument("--visit", default="", help="the visit's label for the PDF, e.g. pre-op")
    parser.add_argument("--visit-date", default="", help="the visit's date for the PDF")
    parser.set_defaults(func=run)
    one_line_usage_errors(parser)


def options_from(args: argparse.Namespace) -> ProcessOptions:
    for path in args.trials:
        check_input_file(path, "trial")
    if args.static:
        check_input_file(args.static, "static trial")
    return ProcessOptions(
        static_path=args.static,
        marker_map=load_marker_map(args.markers) if args.markers else None,
        hip_method=args.hip_method,
        height_mm=None if args.height_m is None else 1000.0 * args.height_m,
        mass_kg=args.mass_kg,
    )


def run(args: argparse.Namespace) -> int:
    options = options_from(args)
    check_output_folder(args.output)
    normal = load_normative_set(args.normal_set) if args.normal_set else None
    header = ReportHeader(
        patient=args.patient or "(not given)",
        patient_id=args.patient_id,
        visit=args.visit,
        visit_date=args.visit_date,
        trials=tuple(args.trials),
        height_m=args.height_m,
        mass_kg=args.mass_kg,
        generated=f"gaitlab {code_version()}",
    )
    data, warnings = export_bytes(list(args.trials), args.format, options, normal, header)
    write_bytes(data, args.output)
    for warning in warnings:
        print(f"gaitlab: warning: {warning}", file=sys.stderr)
    return 0
