"""`gaitlab fit SUBJECT.json [--model sum|continuous] [-o OUT.json]`: fit the thesis's full-half-cycle
model to a subject's chosen trial and write `gaitlab.fit.v1` (contracts.md) to OUT.json or stdout.

Relative paths in the subject document are relative to the subject file. The CLI composes
process → fit: the subject's trials are processed with its height and mass
(`gaitlab.pipeline.process_subject`), then fitted (`gaitlab.pipeline.fit.subject_fit.fit_subject`). Progress
(with the elapsed time) and, at the end, a human summary (RMS per channel group, phases, warnings)
go to stderr; the JSON document goes to OUT.json or stdout. The first fit on a machine also
compiles the dynamics engine (numba; about a minute, cached afterwards: `make install` does it once).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

from gaitlab.app.cli.output import write_output
from gaitlab.pipeline.documents.fit import (
    SubjectDocument,
    resolve_paths,
    subject_document,
)
from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.fit.subject_fit import fit_subject
from gaitlab.pipeline.fit.sum_model import MOMENT_MODES
from gaitlab.pipeline.process_subject import process_subject

MAX_SUBJECT_BYTES = 5_000_000


def register(parser: argparse.ArgumentParser) -> None:
    """`gaitlab fit`'s arguments (its one-line help is in gaitlab.app.cli.main.COMMANDS)."""
    parser.description = __doc__.splitlines()[0]
    parser.add_argument("subject", metavar="SUBJECT.json", help="gaitlab.subject.v1 document")
    parser.add_argument(
        "--model",
        choices=("sum", "continuous"),
        default="sum",
        help="the thesis model to fit (default sum; continuous: Chapter 6)",
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of the multi-start (deterministic)")
    parser.add_argument(
        "--moments",
        choices=tuple(MOMENT_MODES),
        default="tracked",
        help="tracked (default): the Sum model's moments are pulled toward the trial's own inverse "
        "dynamics; predicted: not, as in the thesis, so their RMS is an independent check (docs/fits.md)",
    )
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
        raise GaitlabError(
            f"subject file {path} is not valid JSON ({error.msg} at line {error.lineno})"
        ) from None
    if not isinstance(doc, dict):
        raise GaitlabError(f"subject file {path} must hold a JSON object (a gaitlab.subject.v1 document)")
    return subject_document(resolve_paths(doc, file.resolve().parent))


class Progress:
    """Progress lines on stderr with the time since the fit started."""

    def __init__(self) -> None:
        self.started = time.monotonic()

    def elapsed_s(self) -> float:
        return time.monotonic() - self.started

    def __call__(self, fraction: float, message: str) -> None:
        print(
            f"gaitlab fit: [{_clock(self.elapsed_s())}] {100 * fraction:3.0f} % {message}",
            file=sys.stderr,
            flush=True,
        )


def _clock(seconds: float) -> str:
    minutes, rest = divmod(int(round(seconds)), 60)
    return f"{minutes:d}:{rest:02d}"


SUMMARY_LINES = (
    ("segment_angle_deg", "segment angles", "°"),
    ("joint_centre_mm", "joint centres", "mm"),
    ("moment_Nm", "joint moments", "N·m"),
    ("grf_percent_bw", "ground reaction", "%BW"),
)


def summary_text(document: dict[str, Any], elapsed_s: float, output: str | None) -> str:
    """What a person reads at the end of a fit (the JSON holds everything)."""
    trial = str(document.get("trial_sha256", ""))[:12]
    lines = [
        (
            f"gaitlab fit: done in {_clock(elapsed_s)} — {document.get('model', '?')} model, "
            f"subject {document.get('subject_id', '?')}, trial {trial}"
        )
    ]
    summary = document.get("summary") or {}
    for key, label, unit in SUMMARY_LINES:
        value = summary.get(key)
        shown = f"{value:.2f} {unit}" if isinstance(value, (int, float)) and math.isfinite(value) else "—"
        lines.append(f"  RMS {label + ':':17} {shown}")
    phases = document.get("phases") or []
    if phases:
        lines.append(
            "  phases: "
            + ", ".join(
                f"{p.get('name')} {p.get('start_s', 0):.3f}–{p.get('end_s', 0):.3f} s" for p in phases
            )
        )
    for warning in document.get("warnings") or []:
        lines.append(f"  warning: {warning}")
    lines.append(
        f"  the fit document (gaitlab.fit.v1) is in {output}"
        if output
        else "  the fit document (gaitlab.fit.v1) follows on stdout"
    )
    return "\n".join(lines)


def _clean(value: Any) -> Any:
    """NaN/inf → null so the output is strict JSON."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_clean(v) for v in value]
    return value


def run(args: argparse.Namespace) -> int:
    subject = read_subject(args.subject)
    progress = Progress()
    progress(0.0, "processing trials")
    trials = process_subject(subject)
    document = _clean(
        fit_subject(
            subject,
            trials,
            model=args.model,
            seed=args.seed,
            progress=progress,
            settings=MOMENT_MODES[args.moments] or None,
        ).model_dump(by_alias=True, mode="json")
    )
    text = json.dumps(document, allow_nan=False)
    print(summary_text(document, progress.elapsed_s(), args.output), file=sys.stderr, flush=True)
    write_output(text, args.output)
    return 0
