"""Process a walking trial (C3D or Vicon Nexus CSV) into a gaitlab.trial.v1 document.

`gaitlab process TRIAL [--static STATIC] [--markers MAP.json] [--hip-method …] [--height-m H]
[--mass-kg M] [-o OUT.json]` writes the document (contracts.md) to OUT.json, or to stdout without -o.
`--height-m/--mass-kg` (the subject's) are used in place of the files' (docs/processing.md).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import NoReturn

from gaitlab.app.cli.output import write_output
from gaitlab.app.core.version import code_version
from gaitlab.pipeline.errors import GaitlabError

HIP_METHODS = ("harrington", "davis")


def register(parser: argparse.ArgumentParser) -> None:
    """`gaitlab process`'s arguments (its one-line help is in gaitlab.app.cli.main.COMMANDS)."""
    parser.description = __doc__.splitlines()[0]
    parser.add_argument("trial", metavar="TRIAL", help="walking trial: .c3d or Nexus CSV export")
    parser.add_argument("--static", metavar="STATIC", help="static (standing) trial of the subject")
    parser.add_argument(
        "--markers",
        metavar="MAP.json",
        help='JSON object canonical name → label in the file, e.g. {"LASI": "L_IAS"}',
    )
    parser.add_argument(
        "--hip-method",
        choices=HIP_METHODS,
        default="harrington",
        help="hip joint centre regression (default harrington)",
    )
    parser.add_argument(
        "--height-m", type=float, metavar="H", help="the subject's height in m, used in place of the file's"
    )
    parser.add_argument(
        "--mass-kg", type=float, metavar="M", help="the subject's mass in kg, used in place of the file's"
    )
    parser.add_argument("-o", "--output", metavar="OUT.json", help="write here instead of stdout")
    parser.set_defaults(func=run)
    one_line_usage_errors(parser)


def one_line_usage_errors(parser) -> None:
    """Usage mistakes as the contract's one line `gaitlab: error: …` (exit 2), not argparse's two."""

    def error(message: str) -> NoReturn:
        sys.stderr.write(f"gaitlab: error: {message}; see `{parser.prog} --help`\n")
        raise SystemExit(2)

    parser.error = error


def run(args: argparse.Namespace) -> int:
    # deferred: the pipeline's imports (numpy, scipy, ezc3d: ~1.3 s) only when a trial is processed,
    # not for --help or a usage error
    from gaitlab.pipeline.process import process_trial  # noqa: PLC0415

    marker_map = load_marker_map(args.markers) if args.markers else None
    for path, what in ((args.trial, "trial"), (args.static, "static trial")):
        if path is not None:
            check_input_file(path, what)
    check_output_folder(args.output)
    document = process_trial(
        args.trial,
        static_path=args.static,
        marker_map=marker_map,
        hip_method=args.hip_method,
        subject_height_mm=None if args.height_m is None else 1000.0 * args.height_m,
        subject_mass_kg=args.mass_kg,
    )
    document = document.model_copy(update={"code_version": code_version()})
    text = json.dumps(document.model_dump(mode="json"), allow_nan=False)
    write_output(text, args.output)
    return 0


def check_input_file(path: str, what: str) -> None:
    file = Path(path)
    if not file.exists():
        raise GaitlabError(f"{what} {path} does not exist; check the path")
    if file.is_dir():
        raise GaitlabError(f"{what} {path} is a directory; give a .c3d or Nexus .csv file")


def load_marker_map(path: str) -> dict[str, str]:
    """The --markers JSON: an object of canonical name → file label (both strings)."""
    check_input_file(path, "marker map")
    try:
        mapping = json.loads(Path(path).read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as error:
        raise GaitlabError(
            f"marker map {path} is not valid JSON ({error}); write an object such "
            'as {"LASI": "L_IAS", "RASI": "R_IAS"}'
        ) from None
    if not isinstance(mapping, dict) or not all(
        isinstance(k, str) and isinstance(v, str) for k, v in mapping.items()
    ):
        raise GaitlabError(
            f"marker map {path} must be a JSON object of canonical name → marker "
            'label strings, e.g. {"LASI": "L_IAS"}'
        )
    return mapping


def check_output_folder(output: str | None) -> None:
    """Fail before the work when -o points into a folder that does not exist."""
    if output is None:
        return
    folder = Path(output).parent
    if not folder.is_dir():
        raise GaitlabError(f"cannot write {output}: folder {folder} does not exist")
