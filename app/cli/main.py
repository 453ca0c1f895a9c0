"""The `gaitlab` command line (contract: ../shared/docs/contracts.md, "CLI").

Each sub-command lives in its own module under `gaitlab.app.cli` and exposes
`register(subparsers)`, which adds its parser and sets `func(args) -> int` as the default.
A user-fixable problem (`GaitlabError`) becomes one line `gaitlab: error: …` on stderr and exit 2;
anything else is a bug: one line saying so (the traceback only with `--debug`) and exit 70.
"""

from __future__ import annotations

import argparse
import logging
import sys
import traceback

from gaitlab.app.cli import (
    bench,
    check_files,
    check_integrity,
    demo,
    export,
    fit,
    plot,
    process,
    regress,
    reprocess,
    serve,
    simulate,
    study,
    token,
    warm_up,
    worker,
)
from gaitlab.app.core.version import code_version
from gaitlab.pipeline.errors import GaitlabError, escape_controls

# The sub-commands in the order `gaitlab --help` lists them; a new one is a module here.
COMMANDS = (
    process,
    simulate,
    fit,
    study,
    serve,
    worker,
    regress,
    reprocess,
    token,
    bench,
    demo,
    warm_up,
    check_integrity,
    export,
    plot,
    check_files,
)

EXIT_USER_ERROR = 2
EXIT_INTERNAL_ERROR = 70


class OneLineErrorParser(argparse.ArgumentParser):
    """Usage mistakes print one line, `gaitlab: error: …` (with a hint to --help), and exit 2."""

    def error(self, message: str):  # type: ignore[override]
        self.exit(EXIT_USER_ERROR, f"gaitlab: error: {message} (see '{self.prog} --help')\n")


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineErrorParser(prog="gaitlab", description=__doc__.splitlines()[0])
    parser.add_argument(
        "--version",
        action="version",
        version=f"gaitlab {code_version()}",
        help="print gaitlab's version (package version + git commit) and exit",
    )
    parser.add_argument("--debug", action="store_true", help="show tracebacks of internal errors")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for command in COMMANDS:
        command.register(subparsers)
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
    parser = build_parser()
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
