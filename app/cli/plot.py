"""Draw a trial's (or a visit's) clinical gait curves as PNG, SVG or PDF.

`gaitlab plot TRIAL… -o OUT.png|OUT.svg|OUT.pdf [--normal-set KEY] [--title TEXT] [processing options]`

Left red, right green, mean ± 1 SD over every gait cycle of the trials; the normal set's band in
grey, with bars where a side's mean is outside it. The format comes from OUT's suffix.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from gaitlab.app.cli.export import add_processing_options, options_from
from gaitlab.app.cli.output import write_bytes
from gaitlab.app.cli.process import check_output_folder, one_line_usage_errors
from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.exports.figures import FORMATS
from gaitlab.pipeline.exports.trial_exports import figure_bytes
from gaitlab.pipeline.normative.sets import load_normative_set


def register(parser: argparse.ArgumentParser) -> None:
    """`gaitlab plot`'s arguments (its one-line help is in gaitlab.app.cli.main.COMMANDS)."""
    parser.description = __doc__.splitlines()[0]
    parser.add_argument(
        "trials",
        nargs="+",
        metavar="TRIAL",
        help="walking trial(s) (.c3d / Nexus .csv) or processed document(s) (.json)",
    )
    parser.add_argument(
        "-o", "--output", required=True, metavar="OUT", help="the figure to write: .png, .svg or .pdf"
    )
    parser.add_argument("--title", default="", help="a title above the curves")
    add_processing_options(parser)
    parser.set_defaults(func=run)
    one_line_usage_errors(parser)


def run(args: argparse.Namespace) -> int:
    kind = Path(args.output).suffix.lower().lstrip(".")
    if kind not in FORMATS:
        raise GaitlabError(
            f"cannot tell the figure format from {args.output!r}; end it in "
            f"{', '.join('.' + f for f in FORMATS)}"
        )
    options = options_from(args)
    check_output_folder(args.output)
    normal = load_normative_set(args.normal_set) if args.normal_set else None
    write_bytes(figure_bytes(list(args.trials), kind, options, normal, title=args.title), args.output)
    return 0
