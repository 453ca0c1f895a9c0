"""Subjects and the `gaitlab.subject.v1` documents built from them (service functions: routes and
jobs call these; no SQL elsewhere for subjects)."""

from __future__ import annotations

import re
from typing import Any

from sqlalchemy import select
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session, defer

from gaitlab.app.core.errors import Conflict, NotFound
from gaitlab.app.db.models import Subject, Trial, TrialState, iso_utc
from gaitlab.pipeline.documents.fit import SUBJECT_ID_PATTERN
from gaitlab.pipeline.documents.fit import Subject as SubjectDoc
from gaitlab.pipeline.documents.trial import TrialDocument
from gaitlab.pipeline.errors import GaitlabError

SUBJECT_SCHEMA = "gaitlab.subject.v1"


def create_subject(session: Session, document: dict[str, Any]) -> Subject:
    """Store a subject from a gaitlab.subject.v1 document without paths (already validated)."""
    subject = Subject(
        code=document["id"], height_m=document["height_m"], mass_kg=document["mass_kg"], document=document
    )
    try:
        with session.begin_nested():
            session.add(subject)
    except IntegrityError:
        raise Conflict(
            f"a subject with id {document['id']!r} exists already; choose another "
            "lab code or use GET /subjects/{id}"
        ) from None
    return subject


EDITABLE = ("id", "height_m", "mass_kg", "segment_lengths_m", "markers")


def update_subject(session: Session, subject: Subject, changes: dict[str, Any]) -> Subject:
    """Correct a subject: any of `EDITABLE` (already validated; `id` renames the lab code)."""
    unknown = set(changes) - set(EDITABLE)
    if unknown:
        raise GaitlabError(f"cannot change {', '.join(sorted(unknown))} of a subject")
    document = {**subject.document, **changes}
    subject.document = {k: v for k, v in document.items() if v is not None}
    subject.height_m, subject.mass_kg = document["height_m"], document["mass_kg"]
    if changes.get("id") and changes["id"] != subject.code:
        subject.code = changes["id"]
    try:
        with session.begin_nested():
            session.flush()
    except IntegrityError:
        raise Conflict(
            f"a subject with id {changes['id']!r} exists already; choose another lab code"
        ) from None
    return subject


CODE_PATTERN = re.compile(SUBJECT_ID_PATTERN)


def get_subject(session: Session, code: str) -> Subject:
    subject = None
    if CODE_PATTERN.match(code):  # anything else cannot exist (and never reaches SQL)
        subject = session.scalar(select(Subject).where(Subject.code == code))
    if subject is None:
        raise no_subject(code)
    return subject


def no_subject(code: str) -> NotFound:
    return NotFound(f"no subject with id {code!r}; GET /subjects lists them")


def list_subjects(session: Session, *, limit: int = 100, offset: int = 0) -> list[Subject]:
    return list(session.scalars(select(Subject).order_by(Subject.id).limit(limit).offset(offset)))


def subject_view(subject: Subject) -> dict[str, Any]:
    return {
        **subject.document,
        "schema": SUBJECT_SCHEMA,
        "id": subject.code,
        "created_at": iso_utc(subject.created_at),
    }


def subject_trials(session: Session, subject: Subject, *, with_result: bool = True) -> list[Trial]:
    query = select(Trial).where(Trial.subject_id == subject.id).order_by(Trial.id)
    if not with_result:
        query = query.options(defer(Trial.result))
    return list(session.scalars(query))


def fit_subject_of(subject: Subject) -> SubjectDoc:
    """The stored subject as the pipeline's `Subject` (gaitlab.subject.v1 without paths)."""
    return SubjectDoc.model_validate(
        {
            k: v
            for k, v in subject.document.items()
            if k in ("id", "height_m", "mass_kg", "segment_lengths_m", "markers")
        }
    )


def subject_input(
    session: Session, subject: Subject, fit_trial_id: int | None = None
) -> tuple[list[Trial], dict[str, str]]:
    """The walking trials a fit uses, the chosen one (`fit_trial_id`, else the first) first, all
    but those whose processing failed (the fit reads their stored `gaitlab.trial.v1` documents:
    `trial_documents`; nothing is re-processed), and the inputs' sha256 by role (for provenance and
    idempotency). Trials still being processed are included: the fit job waits for them."""
    walks = [t for t in subject_trials(session, subject, with_result=False) if t.kind == "walk"]
    if not walks:
        raise Conflict(
            f"subject {subject.code!r} has no walking trial yet; upload one with "
            "POST /subjects/{id}/trials?kind=walk first"
        )
    if fit_trial_id is not None:
        chosen = next((t for t in walks if t.id == fit_trial_id), None)
        if chosen is None:
            raise NotFound(f"trial {fit_trial_id} is not a walking trial of subject {subject.code!r}")
        if chosen.state == TrialState.failed:
            raise Conflict(
                f"trial {chosen.id} failed processing ({chosen.error}); reprocess it or choose another trial"
            )
        walks = [chosen] + [t for t in walks if t is not chosen]
    usable = [t for t in walks if t.state != TrialState.failed]
    if not usable:
        raise Conflict(
            f"every walking trial of subject {subject.code!r} failed processing "
            f"({walks[0].error}); reprocess one or upload another"
        )
    statics = [t for t in subject_trials(session, subject, with_result=False) if t.kind == "static"]
    shas = {f"trial:{t.id}:{t.kind}": t.sha256 for t in statics + usable}
    shas["fit_trial"] = usable[0].sha256
    return usable, shas


class NotReady(Conflict):
    """A trial the fit needs is still being processed (the fit job waits: it is retried)."""


def trial_documents(trials: list[Trial]) -> list[TrialDocument]:
    """The stored gaitlab.trial.v1 documents of the trials, validated; NotReady while any of them
    is not processed yet."""
    pending = [t for t in trials if t.state != TrialState.processed]
    if pending:
        raise NotReady(
            "the fit waits for the processing of trial(s) "
            + ", ".join(f"{t.id} ({t.state.value})" for t in pending)
        )
    return [TrialDocument.model_validate(t.result) for t in trials]
