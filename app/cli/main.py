"""The `gaitlab` command line (contract: ../shared/docs/contracts.md, "CLI").

Each sub-command lives in its own module under `gaitlab.app.cli` (the table COMMANDS below) and
exposes `register(parser)`, which adds its arguments to the sub-command's parser and sets
`func(args) -> int` as the default; the module is imported only for the command being run.
A user-fixable problem (`GaitlabError`) becomes one line `gaitlab: error: …` on stderr and exit 2;
anything else is a bug: one line saying so (the traceback only with `--debug`) and exit 70.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys
import traceback
from collections.abc import Sequence
from typing import Any, NoReturn

from gaitlab.app.core.version import code_version
from gaitlab.pipeline.errors import GaitlabError, escape_controls

# The sub-commands in the order `gaitlab --help` lists them: name → (its module under
# gaitlab.app.cli, its one-line help). A command's module is imported only when that command is
# parsed — the modules import SciPy, SQLAlchemy, uvicorn, … (~4 s of CPU for all of them), and
# `gaitlab --help` or `gaitlab token list` need none of that. A new command is a row here.
COMMANDS: dict[str, tuple[str, str]] = {
    "process": ("process", "process a walking trial (C3D or Vicon Nexus CSV) into gaitlab.trial.v1 JSON"),
    "simulate": ("simulate", "simulate a planar chain or a thesis ladder model (gaitlab.simulate.v1 JSON)"),
    "fit": ("fit", "fit the Sum (or Continuous) model to a subject's trial"),
    "study": ("study", "process and fit a cohort (a manifest), with the cohort report"),
    "serve": ("serve", "run the HTTP API (and queue workers)"),
    "worker": ("worker", "run job-queue workers"),
    "regress": ("regress", "re-run stored fits and compare (for CI)"),
    "reprocess": ("reprocess", "process failed or cancelled trials again"),
    "token": ("token", "create, list or revoke API tokens"),
    "bench": ("bench", "run a benchmark (process, dynamics, fit, api)"),
    "demo": ("demo", "process the shipped demo trial and print a summary"),
    "warm-up": (
        "warm_up",
        "compile the dynamics engine once by fitting the demo trial (then the first real fit is fast)",
    ),
    "check-integrity": ("check_integrity", "re-hash the stored files and reconcile them with the database"),
    "export": (
        "export",
        "export curves (CSV), the C3D with gaitlab's outputs, OpenSim .trc/.mot, or the PDF clinical summary",
    ),
    "plot": ("plot", "draw the clinical gait curves (PNG, SVG or PDF)"),
    "check-files": ("check_files", "check which trial files of a folder process, one line per file"),
}

EXIT_USER_ERROR = 2
EXIT_INTERNAL_ERROR = 70


class OneLineErrorParser(argparse.ArgumentParser):
    """Usage mistakes print one line, `gaitlab: error: …` (with a hint to --help), and exit 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_USER_ERROR, f"gaitlab: error: {message} (see '{self.prog} --help')\n")


class PrintVersion(argparse.Action):
    """--version: the code version, asked of git only when the option is given (two `git`
    processes: not for every `gaitlab --help`)."""

    def __init__(self, option_strings: Sequence[str], dest: str, **kwargs: Any) -> None:
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS, **kwargs)

    def __call__(
        self,
        parser: argparse.ArgumentParser,
        namespace: argparse.Namespace,
        values: str | Sequence[Any] | None,
        option_string: str | None = None,
    ) -> None:
        sys.stdout.write(f"gaitlab {code_version()}\n")
        parser.exit()


def build_parser(argv: list[str] | None = None) -> argparse.ArgumentParser:
    """The parser for `argv`: every command listed with its help, and the arguments of the one
    `argv` names (its module imported); argv=None: of every command (all modules imported)."""
    parser = OneLineErrorParser(prog="gaitlab", description=__doc__.splitlines()[0])
    parser.add_argument(
        "--version",
        action=PrintVersion,
        help="print gaitlab's version (package version + git commit) and exit",
    )
    parser.add_argument("--debug", action="store_true", help="show tracebacks of internal errors")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    chosen = None if argv is None else next((a for a in argv if not a.startswith("-")), "")
    for name, (module, help_text) in COMMANDS.items():
        command = subparsers.add_parser(name, help=help_text)
        if chosen is None or name == chosen:
            importlib.import_module(f"gaitlab.app.cli.{module}").register(command)
    return parser


def undocumented(parser: argparse.ArgumentParser, prefix: str = "gaitlab") -> list[str]:
    """Every command and option of `parser` (recursively) that has no help text."""
    missing = []
    for action in parser._actions:  # argparse keeps no public list of them
        if isinstance(action, argparse._SubParsersAction):
            helps = {choice.dest: choice.help for choice in action._choices_actions}
            for name, sub in action.choices.items():
                if not helps.get(name):
                    missing.append(f"{prefix} {name}")
                missing += undocumented(sub, f"{prefix} {name}")
        elif not action.help and not isinstance(action, argparse._HelpAction):
            missing.append(f"{prefix} {'/'.join(action.option_strings) or action.dest}")
    return missing


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    parser = build_parser(argv)
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help(sys.stderr)
        return EXIT_USER_ERROR
    logging.basicConfig(
        level=logging.DEBUG if args.debug else logging.WARNING,
        format="%(asctime)s %(levelname)s %(name)s: %(message)s",
    )
    try:
        return int(args.func(args) or 0)
    except GaitlabError as error:
        print(f"gaitlab: error: {error}", file=sys.stderr)
        return EXIT_USER_ERROR
    except KeyboardInterrupt:
        print("gaitlab: error: interrupted", file=sys.stderr)
        return 130
    except Exception as error:  # a bug: say so in one line, never a traceback unless asked
        if args.debug:
            traceback.print_exc()
        print(
            f"gaitlab: error: internal error ({type(error).__name__}: {escape_controls(str(error))}); "
            "this is a bug, please report it with the output of --debug",
            file=sys.stderr,
        )
        return EXIT_INTERNAL_ERROR


if __name__ == "__main__":
    sys.exit(main())
