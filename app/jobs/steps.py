"""What each job kind does, in three steps (the kinds themselves: gaitlab.app.jobs.kinds):

    prepare(session, payload, ctx) -> child input     in the worker, reads the database
    compute(child input, progress) -> value           in a child process: no database, may crash
    store(session, job, payload, value) -> result     in the worker, same transaction as `succeed`

A kind's final failure is not here: kinds.JobKind.on_failed, run by the queue.

    steps_for(name) -> Steps | None     the steps of a kind known to this process
    register(kind, steps)               add a kind and its steps (tests register theirs)
"""

from __future__ import annotations

import hashlib
import json
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

from pydantic import ValidationError
from sqlalchemy import select
from sqlalchemy.orm import Session

from gaitlab.app.core.config import Settings
from gaitlab.app.core.storage import Storage
from gaitlab.app.core.text import safe_json
from gaitlab.app.core.version import code_version
from gaitlab.app.db.models import Fit, Regression, Report, Subject, Trial, TrialState
from gaitlab.app.jobs import kinds
from gaitlab.app.jobs.kinds import (
    CohortReportJob,
    FitJob,
    JobKind,
    RegressionJob,
    SubjectReportJob,
    TrialJob,
)
from gaitlab.app.jobs.queue import ClaimedJob
from gaitlab.app.services.fits import fit_metrics
from gaitlab.app.services.regress import regression_cases, run_cases
from gaitlab.app.services.reports import cohort_report, subject_report
from gaitlab.app.services.subjects import NotReady, fit_subject_of, subject_input, trial_documents
from gaitlab.app.services.trials import trial_summary
from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.fit.subject_fit import fit_subject
from gaitlab.pipeline.process import process_trial

Progress = Callable[..., None]  # progress(fraction in [0, 1], message=None)
Row = TypeVar("Row")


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
class Steps:
    """A kind's steps; `prepare` and `store` get the payload parsed into the kind's type."""

    kind: JobKind[Any]
    prepare_fn: Callable[[Session, Any, Context], dict[str, Any]]
    compute: Callable[[dict[str, Any], Progress], dict[str, Any]]
    store_fn: Callable[[Session, ClaimedJob, Any, dict[str, Any]], dict[str, Any] | None]

    def prepare(self, session: Session, payload: dict[str, Any], ctx: Context) -> dict[str, Any]:
        try:
            typed = self.kind.parse(payload)
        except ValidationError as error:
            raise JobFailure(
                f"the job's payload is not a valid {self.kind.payload_type.__name__}"
                f" ({error.error_count()} errors: {error.errors()[0]['msg']})"
            ) from None
        return self.prepare_fn(session, typed, ctx)

    def store(self, session: Session, job: ClaimedJob, value: dict[str, Any]) -> dict[str, Any] | None:
        return self.store_fn(session, job, self.kind.parse(job.payload), safe_json(value))


def _existing(session: Session, model: type[Row], row_id: int, what: str) -> Row:
    """The row the job is about; JobFailure (not retried) when it was deleted meanwhile (before
    the job ran, or while it ran: the store steps look again)."""
    row = session.get(model, row_id)
    if row is None:
        raise JobFailure(f"{what} {row_id} no longer exists")
    return row


# --- process_trial -----------------------------------------------------------------------------


def _prepare_trial(session: Session, payload: TrialJob, ctx: Context) -> dict[str, Any]:
    trial = _existing(session, Trial, payload.trial_id, "trial")
    subject = session.get_one(Subject, trial.subject_id)  # a trial's subject (foreign key, cascade)
    static = None
    if trial.kind == "walk":
        static = session.scalar(
            select(Trial)
            .where(Trial.subject_id == trial.subject_id, Trial.kind == "static")
            .order_by(Trial.id.desc())
            .limit(1)
        )
    return {
        "path": str(ctx.storage.path_for(trial.sha256)),
        "sha256": trial.sha256,
        "static_path": str(ctx.storage.path_for(static.sha256)) if static else None,
        "static_sha256": static.sha256 if static else None,
        "marker_map": (subject.document or {}).get("markers"),
        "height_m": subject.height_m,
        "mass_kg": subject.mass_kg,
    }


def _compute_trial(data: dict[str, Any], progress: Progress) -> dict[str, Any]:
    started = time.perf_counter()
    height_m, mass_kg = data["height_m"], data["mass_kg"]  # the subject's
    document = process_trial(
        Path(data["path"]),
        static_path=Path(data["static_path"]) if data["static_path"] else None,
        marker_map=data["marker_map"],
        subject_height_mm=None if height_m is None else 1000.0 * height_m,
        subject_mass_kg=mass_kg,
    )
    return {
        "document": document.model_dump(mode="json"),
        "wall_s": time.perf_counter() - started,
        "static_sha256": data["static_sha256"],
        "marker_map": data["marker_map"],
        "height_m": height_m,
        "mass_kg": mass_kg,
    }


def _store_trial(
    session: Session, job: ClaimedJob, payload: TrialJob, value: dict[str, Any]
) -> dict[str, Any]:
    trial = _existing(session, Trial, payload.trial_id, "trial")
    trial.state, trial.error, trial.result = TrialState.processed, None, value["document"]
    trial.summary = trial_summary(value["document"])
    trial.provenance = {
        "code_version": code_version(),
        "job_id": job.id,
        "inputs": {"trial": trial.sha256, "static": value["static_sha256"]},
        "parameters": {
            "marker_map": value["marker_map"],
            "height_m": value["height_m"],
            "mass_kg": value["mass_kg"],
        },
        "timing": {"wall_s": value["wall_s"]},
    }
    return {"trial_id": trial.id}


# --- fit ---------------------------------------------------------------------------------------


def _prepare_fit(session: Session, payload: FitJob, ctx: Context) -> dict[str, Any]:
    subject = _existing(session, Subject, payload.subject_id, "subject")
    try:
        trials, shas = subject_input(session, subject, payload.trial_id)
        documents = trial_documents(trials)
    except NotReady as error:
        raise JobFailure(str(error), retryable=True) from None
    except GaitlabError as error:
        raise JobFailure(str(error)) from None
    return {
        "subject": fit_subject_of(subject),
        "trials": documents,
        "inputs": shas,
        "model": payload.model,
        "seed": payload.seed,
    }


def _compute_fit(data: dict[str, Any], progress: Progress) -> dict[str, Any]:
    started = time.perf_counter()
    document = fit_subject(
        data["subject"], data["trials"], model=data["model"], seed=data["seed"], progress=progress
    )
    return {
        "document": document.model_dump(by_alias=True, mode="json"),
        "wall_s": time.perf_counter() - started,
        "subject": data["subject"].model_dump(mode="json", exclude_none=True),
        "inputs": data["inputs"],
        "model": data["model"],
        "seed": data["seed"],
    }


def _store_fit(session: Session, job: ClaimedJob, payload: FitJob, value: dict[str, Any]) -> dict[str, Any]:
    _existing(session, Subject, payload.subject_id, "subject")
    subject = value["subject"]
    provenance = {
        "code_version": code_version(),
        "job_id": job.id,
        "inputs": value["inputs"],
        "parameters": {
            "model": value["model"],
            "seed": value["seed"],
            "height_m": subject["height_m"],
            "mass_kg": subject["mass_kg"],
            "segment_lengths_m": subject.get("segment_lengths_m"),
            "trial_id": payload.trial_id,
        },
        "solver": (value["document"] or {}).get("timing"),
        "timing": {"wall_s": value["wall_s"]},
    }
    fit = Fit(
        subject_id=payload.subject_id,
        job_id=job.id,
        model=value["model"],
        document=value["document"],
        summary=fit_metrics(value["document"]),
        provenance=provenance,
    )
    session.add(fit)
    session.flush()
    return {"fit_id": fit.id}


# --- reports -----------------------------------------------------------------------------------


def _prepare_subject_report(session: Session, payload: SubjectReportJob, ctx: Context) -> dict[str, Any]:
    subject = _existing(session, Subject, payload.subject_id, "subject")
    return {"report": subject_report(session, subject.code)}


def _prepare_cohort_report(session: Session, payload: CohortReportJob, ctx: Context) -> dict[str, Any]:
    return {"report": cohort_report(session)}


def _compute_report(data: dict[str, Any], progress: Progress) -> dict[str, Any]:
    return data["report"]


def report_digest(document: dict[str, Any]) -> str:
    """sha256 of a report's canonical JSON (identical reports are stored once)."""
    blob = json.dumps(document, sort_keys=True, separators=(",", ":"), ensure_ascii=False)
    return hashlib.sha256(blob.encode("utf-8")).hexdigest()


def _store_report(
    session: Session, job: ClaimedJob, payload: SubjectReportJob | CohortReportJob, value: dict[str, Any]
) -> dict[str, Any]:
    """A snapshot, unless the newest one of this subject (or the cohort) is identical: then that
    one (N identical requests store one snapshot)."""
    kind = "subject" if isinstance(payload, SubjectReportJob) else "cohort"
    subject_id = getattr(payload, "subject_id", None)
    if subject_id is not None:
        _existing(session, Subject, subject_id, "subject")
    digest = report_digest(value)
    newest = session.scalar(
        select(Report)
        .where(
            Report.kind == kind,
            Report.subject_id.is_(None) if subject_id is None else Report.subject_id == subject_id,
        )
        .order_by(Report.id.desc())
        .limit(1)
    )
    if newest is not None and newest.digest == digest:
        return {"report_id": newest.id, "unchanged": True}
    report = Report(kind=kind, subject_id=subject_id, job_id=job.id, document=value, digest=digest)
    session.add(report)
    session.flush()
    return {"report_id": report.id}


# --- regression --------------------------------------------------------------------------------


def _prepare_regression(session: Session, payload: RegressionJob, ctx: Context) -> dict[str, Any]:
    regression = _existing(session, Regression, payload.regression_id, "regression")
    return {
        "cases": regression_cases(session, ctx.storage, regression.selection),
        "tolerance": regression.tolerance,
    }


def _compute_regression(data: dict[str, Any], progress: Progress) -> dict[str, Any]:
    return run_cases(data["cases"], data["tolerance"], progress=progress)


def _store_regression(
    session: Session, job: ClaimedJob, payload: RegressionJob, value: dict[str, Any]
) -> dict[str, Any]:
    regression = _existing(session, Regression, payload.regression_id, "regression")
    regression.results, regression.passed = value["results"], value["passed"]
    return {"regression_id": regression.id, "passed": value["passed"]}


STEPS: dict[str, Steps] = {}


def register(
    kind: JobKind[Any],
    prepare: Callable[[Session, Any, Context], dict[str, Any]],
    compute: Callable[[dict[str, Any], Progress], dict[str, Any]],
    store: Callable[[Session, ClaimedJob, Any, dict[str, Any]], dict[str, Any] | None],
) -> Steps:
    """Register `kind` (kinds.register) with its steps."""
    kinds.register(kind)
    steps = STEPS[kind.name] = Steps(kind, prepare, compute, store)
    return steps


register(kinds.PROCESS_TRIAL, _prepare_trial, _compute_trial, _store_trial)
register(kinds.FIT, _prepare_fit, _compute_fit, _store_fit)
register(kinds.SUBJECT_REPORT, _prepare_subject_report, _compute_report, _store_report)
register(kinds.COHORT_REPORT, _prepare_cohort_report, _compute_report, _store_report)
register(kinds.REGRESSION, _prepare_regression, _compute_regression, _store_regression)


def steps_for(name: str) -> Steps | None:
    """The steps of kind `name` (importing GAITLAB_JOB_KIND_MODULES when it is not known)."""
    if name not in STEPS:
        kinds.kind_named(name)
    return STEPS.get(name)
