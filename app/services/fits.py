"""Fits: asking for one (an idempotent job) and reading stored ones."""

from __future__ import annotations

import hashlib
import json
from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session, defer

from gaitlab.app.core.errors import NotFound
from gaitlab.app.core.text import safe_json
from gaitlab.app.core.version import code_version
from gaitlab.app.db.models import Fit, Job, Subject
from gaitlab.app.jobs.kinds import FIT, FitJob
from gaitlab.app.services.subjects import fit_subject_of, subject_input


def idempotency_key(kind: str, inputs: dict[str, Any], parameters: dict[str, Any]) -> str:
    """sha256 over the job kind, its inputs' sha256s, its parameters and the code version."""
    blob = json.dumps(
        {"kind": kind, "inputs": inputs, "parameters": parameters, "code_version": code_version()},
        sort_keys=True,
        separators=(",", ":"),
    )
    return hashlib.sha256(blob.encode()).hexdigest()


def request_fit(
    session: Session,
    subject: Subject,
    *,
    model: str,
    trial_id: int | None,
    seed: int,
    max_attempts: int,
    owner_token_id: int | None = None,
) -> tuple[Job, bool]:
    """The fit job for these inputs: the live one if asked before, else a new one (owned by
    `owner_token_id`; QuotaExceeded past that token's quota of live fits)."""
    _, shas = subject_input(session, subject, trial_id)  # 409/404 early
    parameters = {
        "model": model,
        "seed": seed,
        "trial_id": trial_id,
        "subject": fit_subject_of(subject).model_dump(
            mode="json", include={"height_m", "mass_kg", "segment_lengths_m", "markers"}
        ),
    }
    key = idempotency_key(FIT.name, shas, parameters)
    return FIT.enqueue(
        session,
        FitJob(subject_id=subject.id, model=model, trial_id=trial_id, seed=seed),
        max_attempts=max_attempts,
        owner_token_id=owner_token_id,
        idempotency_key=key,
    )


def fit_metrics(document: dict[str, Any] | None) -> dict[str, Any]:
    """The metrics of a gaitlab.fit.v1 document that reports and regressions read (stored beside
    the full document)."""
    document = document or {}
    return {k: document.get(k) for k in ("code_version", "rms", "discontinuities", "summary", "cost")}


def get_fit(session: Session, fit_id: int) -> Fit:
    fit = session.get(Fit, fit_id)
    if fit is None:
        raise NotFound(f"no fit {fit_id}")
    return fit


def fit_view(fit: Fit) -> dict[str, Any]:
    """The stored gaitlab.fit.v1 document, with the service's `fit_id` and `provenance` added
    (text made safe: no lone surrogates or control characters reach a response)."""
    return safe_json({**(fit.document or {}), "fit_id": fit.id, "provenance": fit.provenance})


def fit_for_job(session: Session, job_id: int) -> Fit | None:
    return session.scalar(select(Fit).where(Fit.job_id == job_id))


def subject_fits(session: Session, subject: Subject, *, with_document: bool = True) -> list[Fit]:
    query = select(Fit).where(Fit.subject_id == subject.id).order_by(Fit.id)
    if not with_document:
        query = query.options(defer(Fit.document))
    return list(session.scalars(query))
