"""`gaitlab simulate SPEC.json [-o OUT.json]`: forward dynamics of a planar chain or a ladder model.

Reads a `gaitlab.simulate.v1` document and writes `gaitlab.simulation.v1` (contracts.md) to OUT.json,
or to stdout without -o. A chain that leaves the ground or a loop that cannot close is reported in
the output's `status`, `message` and `events`; bad input is one `gaitlab: error: …` line (exit 2).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any, NoReturn

from gaitlab.app.cli.output import write_output
from gaitlab.pipeline.errors import GaitlabError

MAX_SPEC_BYTES = 20_000_000


def register(parser: argparse.ArgumentParser) -> None:
    """`gaitlab simulate`'s arguments (its one-line help is in gaitlab.app.cli.main.COMMANDS)."""
    parser.description = __doc__.splitlines()[0]
    parser.add_argument("spec", metavar="SPEC.json", help="gaitlab.simulate.v1 document ('-' for stdin)")
    parser.add_argument("-o", "--output", metavar="OUT.json", help="write here instead of stdout")
    parser.set_defaults(func=run)


def _reject_constant(name: str) -> NoReturn:
    raise GaitlabError(f"the spec contains {name}; every number must be finite")


def read_spec(path: str) -> dict[str, Any]:
    if path == "-":
        text = sys.stdin.read(MAX_SPEC_BYTES + 1)
    else:
        file = Path(path)
        if not file.is_file():
            raise GaitlabError(f"spec {path} does not exist or is not a file; check the path")
        if file.stat().st_size > MAX_SPEC_BYTES:
            raise GaitlabError(f"spec {path} is larger than {MAX_SPEC_BYTES // 1_000_000} MB")
        text = file.read_text(encoding="utf-8", errors="replace")
    try:
        return json.loads(text, parse_constant=_reject_constant)
    except json.JSONDecodeError as error:
        raise GaitlabError(
            f"spec {path} is not valid JSON ({error.msg} at line {error.lineno}, column {error.colno})"
        ) from None


def run(args: argparse.Namespace) -> int:
    # deferred: the dynamics engine's imports (numba, scipy: ~1 s) only when a spec runs, not for --help
    from gaitlab.pipeline.documents.simulate import parse_spec, run_spec  # noqa: PLC0415

    document = run_spec(parse_spec(read_spec(args.spec)))
    text = json.dumps(document, allow_nan=False)
    write_output(text, args.output)
    return 0


__all__ = ["read_spec", "register", "run"]
