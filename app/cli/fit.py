"""`gaitlab fit SUBJECT.json [--model sum|continuous] [-o OUT.json]`: fit the thesis's full-half-cycle
model to a subject's chosen trial and write `gaitlab.fit.v1` (contracts.md) to OUT.json or stdout.

Relative paths in the subject document are relative to the subject file. The CLI composes
process → fit: the subject's trials are processed with its height and mass
(`gaitlab.pipeline.process_subject`), then fitted (`gaitlab.pipeline.fit.fit_subject`). Progress
goes to stderr.
"""
from __future__ import annotations

import json
import math
import sys
from pathlib import Path

from gaitlab.app.cli.output import write_output
from gaitlab.pipeline.documents.fit import (
    SubjectDocument,
    resolve_paths,
    subject_document,
)
from gaitlab.pipeline.errors import GaitlabError

MAX_SUBJECT_BYTES = 5_000_000


def register(subparsers) -> None:
    parser = subparsers.add_parser("fit", help="fit the Sum (or Continuous) model to a subject's trial",
                                   description=__doc__.splitlines()[0])
    parser.add_argument("subject", metavar="SUBJECT.json", help="gaitlab.subject.v1 document")
    parser.add_argument("--model", choices=("sum", "continuous"), default="sum")
    parser.add_argument("--seed", type=int, default=0, help="seed of the multi-start (deterministic)")
    parser.add_argument("-o", "--output", metavar="OUT.json", help="write here instead of stdout")
    parser.set_defaults(func=run)


def read_subject(path: str) -> SubjectDocument:
    file = Path(path)
    if not file.is_file():
        raise GaitlabError(f"subject file {path} does not exist or is not a file; check the path")
    if file.stat().st_size > MAX_SUBJECT_BYTES:
        raise GaitlabError(f"subject file {path} is larger than 5 MB; it should be a small JSON document")
    try:
        doc = json.loads(file.read_text(encoding="utf-8", errors="replace"))
    except json.JSONDecodeError as error:
        raise GaitlabError(f"subject file {path} is not valid JSON ({error.msg} at line {error.lineno})") from None
    if not isinstance(doc, dict):
        raise GaitlabError(f"subject file {path} must hold a JSON object (a gaitlab.subject.v1 document)")
    return subject_document(resolve_paths(doc, file.resolve().parent))


def _progress(fraction: float, message: str) -> None:
    print(f"gaitlab fit: {100 * fraction:5.1f} % {message}", file=sys.stderr, flush=True)


def _clean(value):
    """NaN/inf → null so the output is strict JSON."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_clean(v) for v in value]
    return value


def run(args) -> int:
    # deferred: CasADi/IPOPT and processing take ~1 s to import, and every gaitlab command imports this module
    from gaitlab.pipeline.fit import fit_subject
    from gaitlab.pipeline.process_subject import process_subject

    subject = read_subject(args.subject)
    _progress(0.0, "processing trials")
    trials = process_subject(subject)
    document = fit_subject(subject, trials, model=args.model, seed=args.seed, progress=_progress)
    text = json.dumps(_clean(document.model_dump(by_alias=True, mode="json")), allow_nan=False)
    write_output(text, args.output)
    return 0
