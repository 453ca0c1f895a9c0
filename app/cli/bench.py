"""`gaitlab bench NAME [--json]`: run the benchmark module `gaitlab.app.benchmarks.NAME` and print its figures.

Each figure is printed next to the baseline it is compared with in the same run.
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys
from typing import Any

from gaitlab.app.benchmarks import FIGURE_KEYS, available
from gaitlab.app.cli.process import one_line_usage_errors
from gaitlab.pipeline.errors import GaitlabError


def register(parser: argparse.ArgumentParser) -> None:
    """`gaitlab bench`'s arguments (its one-line help is in gaitlab.app.cli.main.COMMANDS)."""
    parser.description = __doc__.splitlines()[0]
    parser.add_argument("name", metavar="NAME", help="benchmark name (a module of gaitlab.app.benchmarks)")
    parser.add_argument("--json", action="store_true", help="print the figures as JSON")
    parser.set_defaults(func=run)
    one_line_usage_errors(parser)


def run(args: argparse.Namespace) -> int:
    names = available()
    if args.name not in names:
        raise GaitlabError(f"unknown benchmark {args.name!r}; available: {', '.join(names) or 'none'}")
    # by name: the module asked for only (each imports what it measures: OpenSim, a server, …)
    module = importlib.import_module(f"gaitlab.app.benchmarks.{args.name}")
    figures = module.run()
    for figure in figures:
        missing = [key for key in FIGURE_KEYS if key not in figure]
        if missing:
            raise RuntimeError(f"benchmark {args.name} figure lacks {', '.join(missing)}")
    if args.json:
        sys.stdout.write(json.dumps(figures, indent=2) + "\n")
    else:
        for figure in figures:
            sys.stdout.write(format_figure(figure) + "\n")
    return 0


def format_figure(figure: dict[str, Any]) -> str:
    ratio = figure.get("ratio")
    ratio_text = f"{ratio:.2f}×" if isinstance(ratio, (int, float)) else "—"
    return (
        f"{figure['name']}: {_number(figure['value'])} {figure['unit']}  vs  "
        f"{figure['baseline_name']}: {_number(figure['baseline_value'])} {figure['unit']}  "
        f"(ratio {ratio_text}; goal {figure['goal']})"
    )


def _number(value: object) -> str:
    return f"{value:.4g}" if isinstance(value, (int, float)) else str(value)
