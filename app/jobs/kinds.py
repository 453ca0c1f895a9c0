"""The job kinds: what each does before, in and after its child process.

    prepare(session, payload, ctx) -> child input     in the worker, reads the database
    compute(child input, progress) -> value           in a child process: no database, may crash
    store(session, job, value) -> job result          in the worker, same transaction as `succeed`
    on_fail(session, job, reason)                     in the worker, when the job has finally failed

Science kinds: process_trial, fit, subject_report, cohort_report, regression. Queue-contract kinds
(used by tests, `gaitlab bench api` and operators checking a deployment; no route enqueues them):
noop, sleep, crash, record.
"""
from __future__ import annotations

import math
import os
import signal
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from sqlalchemy.orm import Session

from gaitlab.app.core.config import Settings
from gaitlab.app.db.models import Fit, Regression, Report, Subject, Trial, TrialState
from gaitlab.app.jobs.queue import ClaimedJob
from gaitlab.app.core.storage import Storage
from gaitlab.app.services.fits import fit_metrics
from gaitlab.app.services.subjects import fit_subject_of, subject_input, trial_documents
from gaitlab.app.services.trials import trial_summary
from gaitlab.app.core.version import code_version
from gaitlab.pipeline.errors import GaitlabError

Progress = Callable[..., None]       # progress(fraction in [0, 1], message=None)


def json_safe(value):
    """A copy with non-finite floats (NaN, ±inf) as None: JSON has no NaN, and PostgreSQL's
    json type refuses it. Everything a job stores passes through this."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    return value


class JobFailure(Exception):
    """A job attempt failed with a reason for the user; `retryable` False for bad input."""

    def __init__(self, reason: str, retryable: bool = False):
        super().__init__(reason)
        self.reason, self.retryable = reason, retryable


@dataclass(frozen=True)
class Context:
    settings: Settings
    storage: Storage


@dataclass(frozen=True)
class JobKind:
    name: str
    prepare: Callable[[Session, dict, Context], dict]
    compute: Callable[[dict, Progress], dict]
    store: Callable[[Session, ClaimedJob, dict], dict | None]
    on_fail: Callable[[Session, ClaimedJob, str], None] | None = None


def _unavailable(what: str, module: str, error: ImportError) -> JobFailure:
    missing = getattr(error, "name", None) or module
    return JobFailure(f"{what} is not available in this build (module {missing} is missing)")


# --- process_trial -----------------------------------------------------------------------------

def _prepare_trial(session: Session, payload: dict, ctx: Context) -> dict:
    trial = session.get(Trial, payload["trial_id"])
    if trial is None:
        raise JobFailure(f"trial {payload['trial_id']} no longer exists")
    subject = session.get(Subject, trial.subject_id)
    static = None
    if trial.kind == "walk":
        static = session.query(Trial).filter(Trial.subject_id == trial.subject_id,
                                             Trial.kind == "static").order_by(Trial.id.desc()).first()
    return {"path": str(ctx.storage.path_for(trial.sha256)), "sha256": trial.sha256,
            "static_path": str(ctx.storage.path_for(static.sha256)) if static else None,
            "static_sha256": static.sha256 if static else None,
            "marker_map": (subject.document or {}).get("markers"),
            "height_m": subject.height_m, "mass_kg": subject.mass_kg}


def _compute_trial(data: dict, progress: Progress) -> dict:
    try:
        from gaitlab.pipeline.process import process_trial
    except ImportError as error:
        raise _unavailable("trial processing", "gaitlab.pipeline.process", error) from None
    started = time.perf_counter()
    height_m, mass_kg = data["height_m"], data["mass_kg"]          # the subject's
    document = process_trial(Path(data["path"]), static_path=Path(data["static_path"])
                             if data["static_path"] else None, marker_map=data["marker_map"],
                             subject_height_mm=None if height_m is None else 1000.0 * height_m,
                             subject_mass_kg=mass_kg)
    return {"document": document.model_dump(mode="json"), "wall_s": time.perf_counter() - started,
            "static_sha256": data["static_sha256"], "marker_map": data["marker_map"],
            "height_m": height_m, "mass_kg": mass_kg}


def _store_trial(session: Session, job: ClaimedJob, value: dict) -> dict:
    trial = session.get(Trial, job.payload["trial_id"])
    trial.state, trial.error, trial.result = TrialState.processed, None, value["document"]
    trial.summary = trial_summary(value["document"])
    trial.provenance = {"code_version": code_version(), "job_id": job.id,
                        "inputs": {"trial": trial.sha256, "static": value["static_sha256"]},
                        "parameters": {"marker_map": value["marker_map"],
                                       "height_m": value["height_m"],
                                       "mass_kg": value["mass_kg"]},
                        "timing": {"wall_s": value["wall_s"]}}
    return {"trial_id": trial.id}


def _fail_trial(session: Session, job: ClaimedJob, reason: str) -> None:
    trial = session.get(Trial, job.payload["trial_id"])
    if trial is not None:
        trial.state, trial.error = TrialState.failed, reason


# --- fit ---------------------------------------------------------------------------------------

def _prepare_fit(session: Session, payload: dict, ctx: Context) -> dict:
    subject = session.get(Subject, payload["subject_id"])
    if subject is None:
        raise JobFailure(f"subject {payload['subject_id']} no longer exists")
    try:
        trials, shas = subject_input(session, subject, payload.get("trial_id"))
    except GaitlabError as error:
        raise JobFailure(str(error)) from None
    return {"subject": fit_subject_of(subject), "trials": trial_documents(trials), "inputs": shas,
            "model": payload["model"], "seed": payload.get("seed", 0)}


def _compute_fit(data: dict, progress: Progress) -> dict:
    from gaitlab.pipeline.fit import fit_subject   # deferred: CasADi/IPOPT load in the job's child only
    started = time.perf_counter()
    document = fit_subject(data["subject"], data["trials"], model=data["model"], seed=data["seed"],
                           progress=progress)
    return {"document": document.model_dump(by_alias=True, mode="json"),
            "wall_s": time.perf_counter() - started, "subject": data["subject"].model_dump(mode="json", exclude_none=True),
            "inputs": data["inputs"], "model": data["model"], "seed": data["seed"]}


def _store_fit(session: Session, job: ClaimedJob, value: dict) -> dict:
    subject = value["subject"]
    provenance = {"code_version": code_version(), "job_id": job.id, "inputs": value["inputs"],
                  "parameters": {"model": value["model"], "seed": value["seed"],
                                 "height_m": subject["height_m"], "mass_kg": subject["mass_kg"],
                                 "segment_lengths_m": subject.get("segment_lengths_m"),
                                 "trial_id": job.payload.get("trial_id")},
                  "solver": (value["document"] or {}).get("timing"),
                  "timing": {"wall_s": value["wall_s"]}}
    fit = Fit(subject_id=job.payload["subject_id"], job_id=job.id, model=value["model"],
              document=value["document"], summary=fit_metrics(value["document"]),
              provenance=provenance)
    session.add(fit)
    session.flush()
    return {"fit_id": fit.id}


# --- reports -----------------------------------------------------------------------------------

def _prepare_subject_report(session: Session, payload: dict, ctx: Context) -> dict:
    from gaitlab.app.services.reports import subject_report
    subject = session.get(Subject, payload["subject_id"])
    if subject is None:
        raise JobFailure(f"subject {payload['subject_id']} no longer exists")
    return {"report": subject_report(session, subject.code)}


def _prepare_cohort_report(session: Session, payload: dict, ctx: Context) -> dict:
    from gaitlab.app.services.reports import cohort_report
    return {"report": cohort_report(session)}


def _compute_report(data: dict, progress: Progress) -> dict:
    return data["report"]


def _store_report(kind: str):
    def store(session: Session, job: ClaimedJob, value: dict) -> dict:
        report = Report(kind=kind, subject_id=job.payload.get("subject_id"), job_id=job.id,
                        document=value)
        session.add(report)
        session.flush()
        return {"report_id": report.id}
    return store


# --- regression --------------------------------------------------------------------------------

def _prepare_regression(session: Session, payload: dict, ctx: Context) -> dict:
    from gaitlab.app.services.regress import regression_cases
    regression = session.get(Regression, payload["regression_id"])
    if regression is None:
        raise JobFailure(f"regression {payload['regression_id']} no longer exists")
    return {"cases": regression_cases(session, ctx.storage, regression.selection),
            "tolerance": regression.tolerance}


def _compute_regression(data: dict, progress: Progress) -> dict:
    from gaitlab.app.services.regress import run_cases
    return run_cases(data["cases"], data["tolerance"], progress=progress)


def _store_regression(session: Session, job: ClaimedJob, value: dict) -> dict:
    regression = session.get(Regression, job.payload["regression_id"])
    regression.results, regression.passed = value["results"], value["passed"]
    return {"regression_id": regression.id, "passed": value["passed"]}


def _fail_regression(session: Session, job: ClaimedJob, reason: str) -> None:
    regression = session.get(Regression, job.payload["regression_id"])
    if regression is not None:
        regression.passed = False


# --- queue-contract kinds ----------------------------------------------------------------------

def _pass(session: Session, payload: dict, ctx: Context) -> dict:
    return dict(payload)


def _noop(data: dict, progress: Progress) -> dict:
    return {"echo": data}


def _sleep(data: dict, progress: Progress) -> dict:
    _mark(data, "start")
    steps = max(1, int(data.get("seconds", 1.0) / 0.05))
    for step in range(steps):
        time.sleep(data.get("seconds", 1.0) / steps)
        progress((step + 1) / steps)
    _mark(data, "done")
    return {"slept_s": data.get("seconds", 1.0)}


def _crash(data: dict, progress: Progress) -> dict:
    how = data.get("how", "segv")
    if how == "segv":
        os.kill(os.getpid(), signal.SIGSEGV)
    if how == "memory":
        blocks = [bytearray(64 << 20) for _ in range(1 << 12)]  # 256 GB: hits the memory limit
        return {"blocks": len(blocks)}
    if how == "hang":
        time.sleep(1e6)
    if how == "user":
        raise GaitlabError("a user-fixable problem (test)")
    raise RuntimeError("a bug inside the job (test)")


def _mark(data: dict, what: str) -> None:
    """Leave evidence that this execution happened (queue tests count these files)."""
    folder = data.get("marker_dir")
    if folder:
        name = f"{data.get('tag', 'job')}.{what}.{os.getpid()}.{time.monotonic_ns()}"
        Path(folder, name).touch()


def _record(data: dict, progress: Progress) -> dict:
    _mark(data, "run")
    return {"recorded": True}


def _store_value(session: Session, job: ClaimedJob, value: dict) -> dict:
    return value


KINDS: dict[str, JobKind] = {k.name: k for k in (
    JobKind("process_trial", _prepare_trial, _compute_trial, _store_trial, _fail_trial),
    JobKind("fit", _prepare_fit, _compute_fit, _store_fit),
    JobKind("subject_report", _prepare_subject_report, _compute_report, _store_report("subject")),
    JobKind("cohort_report", _prepare_cohort_report, _compute_report, _store_report("cohort")),
    JobKind("regression", _prepare_regression, _compute_regression, _store_regression,
            _fail_regression),
    JobKind("noop", _pass, _noop, _store_value),
    JobKind("sleep", _pass, _sleep, _store_value),
    JobKind("crash", _pass, _crash, _store_value),
    JobKind("record", _pass, _record, _store_value),
)}
