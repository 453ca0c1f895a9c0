"""Every subject of a study processed and fitted in worker processes (`jobs` of them, default every
core), each subject's documents written by its worker as soon as they exist; what is already in the
study folder is read, not redone. One subject's failure (a GaitlabError: what is wrong; anything
else: a bug, with its type and traceback in the failure document) is recorded and the others go
on. Ctrl-C stops the workers (their unfinished documents were never renamed into place) and says
how to resume: run the same command again.
"""

from __future__ import annotations

import json
import multiprocessing
import os
import signal
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from gaitlab.app.study.store import SubjectPlan, write_atomic
from gaitlab.pipeline.documents.fit import FitDocument
from gaitlab.pipeline.documents.trial import TrialDocument
from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.fit.subject_fit import fit_subject
from gaitlab.pipeline.process_subject import process_for_subject


@dataclass
class Outcome:
    """What one subject's task did: fits computed / found, failures {model: reason}, fit walls."""

    subject_id: str
    fitted: list[str] = field(default_factory=list)
    cached: list[str] = field(default_factory=list)
    failed: dict[str, str] = field(default_factory=dict)
    trials_processed: int = 0
    trials_cached: int = 0
    fit_wall_s: list[float] = field(default_factory=list)


def _trial_documents(plan: SubjectPlan, out: Outcome) -> list[TrialDocument]:
    docs = []
    for path, doc_path in zip(plan.trial_paths, plan.trial_docs, strict=True):
        if doc_path.is_file():
            docs.append(TrialDocument.model_validate_json(doc_path.read_text(encoding="utf-8")))
            out.trials_cached += 1
            continue
        doc = process_for_subject(plan.subject, path, plan.subject.static)
        write_atomic(doc_path, doc.model_dump_json())
        docs.append(doc)
        out.trials_processed += 1
    return docs


def _failure(plan: SubjectPlan, model: str, error: BaseException, out: Outcome) -> None:
    user = isinstance(error, GaitlabError)
    reason = str(error) if user else f"internal error ({type(error).__name__}: {error}); this is a bug"
    out.failed[model] = reason
    record = {
        "subject_id": plan.subject.id,
        "model": model,
        "reason": reason,
        "kind": "user" if user else "bug",
        "traceback": None if user else traceback.format_exc(),
    }
    write_atomic(plan.failure_docs[model], json.dumps(record, indent=1))


def run_subject(plan: SubjectPlan, seed: int = 0) -> Outcome:
    """Process the subject's trials and fit each model (in a worker process)."""
    out = Outcome(plan.subject.id)
    todo = [m for m, p in plan.fit_docs.items() if not p.is_file()]
    out.cached = [m for m in plan.fit_docs if m not in todo]
    for path in plan.failure_docs.values():
        path.unlink(missing_ok=True)
    if not todo:
        return out
    try:
        trials = _trial_documents(plan, out)
    except Exception as error:  # recorded for this subject (a bug says so); the study goes on
        for model in todo:
            _failure(plan, model, error, out)
        return out
    for model in todo:
        try:
            started = time.perf_counter()
            fit = fit_subject(
                plan.subject, trials, model=model, seed=seed, settings=plan.fit_settings or None
            )
            write_atomic(plan.fit_docs[model], fit.model_dump_json(by_alias=True))
            out.fit_wall_s.append(time.perf_counter() - started)
            out.fitted.append(model)
        except Exception as error:  # as above: named in the report, the others go on
            _failure(plan, model, error, out)
    return out


def _worker_init() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle


def default_jobs() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def run_plans(
    plans: list[SubjectPlan], jobs: int, on_outcome: Callable[[Outcome], None], seed: int = 0
) -> list[Outcome]:
    """Run every plan in `jobs` worker processes; `on_outcome` after each subject. On Ctrl-C the
    workers are terminated (no document is half-written) and KeyboardInterrupt propagates."""
    outcomes: list[Outcome] = []
    pool = multiprocessing.get_context("fork").Pool(max(1, min(jobs, len(plans))), initializer=_worker_init)
    try:
        for outcome in pool.imap_unordered(_run_one, [(p, seed) for p in plans]):
            outcomes.append(outcome)
            on_outcome(outcome)
        pool.close()
    except BaseException:
        pool.terminate()
        raise
    finally:
        pool.join()
    return outcomes


def _run_one(args: tuple[SubjectPlan, int]) -> Outcome:
    return run_subject(*args)


def load_fit(path: Path) -> FitDocument:
    return FitDocument.model_validate_json(path.read_text(encoding="utf-8"))
