"""Visits and trial edits:
    GET/POST /subjects/{id}/visits, PATCH/DELETE /subjects/{id}/visits/{visit_id},
    PATCH /trials/{id} (kind, visit, subject), DELETE /trials/{id}, GET /deletions (admin).
Creating and editing need `upload` (admin, uploader); deleting needs `admin` and leaves a
`deletions` row (who, when, what, the files' sha256) beside the audit log line."""

from __future__ import annotations

import datetime as dt
from typing import Annotated, Any, Literal

from fastapi import APIRouter, Path, Query
from pydantic import BaseModel, ConfigDict, Field
from sqlalchemy.orm import Session

from gaitlab.app.api.deps import ReadSession, WriteSession, require
from gaitlab.app.api.problems import responses
from gaitlab.app.api.schemas import MAX_ID
from gaitlab.app.core.security import Principal, audit
from gaitlab.app.db.models import Subject, Trial, iso_utc
from gaitlab.app.services import visits
from gaitlab.app.services.subjects import get_subject
from gaitlab.app.services.trials import get_trial

router = APIRouter(tags=["visits"], responses=responses(400, 401, 403, 404, 422))
VisitId = Annotated[int, Path(ge=1, le=MAX_ID)]


class VisitIn(BaseModel):
    model_config = ConfigDict(extra="forbid")
    date: dt.date | None = Field(None, description="the visit's day (default: today)")
    label: str | None = Field(None, max_length=visits.LABEL_MAX, description='e.g. "pre-op"')
    notes: str | None = Field(None, max_length=visits.NOTES_MAX)

    def fields(self) -> visits.VisitFields:
        return visits.VisitFields(self.date, self.label, self.notes)


class VisitOut(BaseModel):
    visit_id: int
    date: str
    label: str
    notes: str
    trial_count: int
    created_at: str | None


class TrialPatch(BaseModel):
    model_config = ConfigDict(extra="forbid")
    kind: Literal["static", "walk"] | None = None
    visit_id: int | None = Field(None, ge=1, le=MAX_ID)
    subject_id: str | None = Field(None, description="move the trial to this subject (a wrong upload)")


class TrialEdited(BaseModel):
    trial_id: int
    subject_id: str
    visit_id: int | None
    kind: str


@router.get("/subjects/{subject_id}/visits", response_model=list[VisitOut])
def get_visits(
    subject_id: str, session: ReadSession, principal: Annotated[Principal, require("read")]
) -> list[dict[str, Any]]:
    subject = get_subject(session, subject_id)
    counts = visits.visit_trial_counts(session, subject)
    return [visits.visit_view(v, counts.get(v.id, 0)) for v in visits.list_visits(session, subject)]


@router.post("/subjects/{subject_id}/visits", status_code=201, response_model=VisitOut)
def post_visit(
    subject_id: str, body: VisitIn, session: WriteSession, principal: Annotated[Principal, require("upload")]
) -> dict[str, Any]:
    subject = get_subject(session, subject_id)
    visit = visits.create_visit(session, subject, body.fields())
    audit(principal, "visit.create", subject=subject.code, visit=visit.id)
    return visits.visit_view(visit)


@router.patch("/subjects/{subject_id}/visits/{visit_id}", response_model=VisitOut)
def patch_visit(
    subject_id: str,
    visit_id: VisitId,
    body: VisitIn,
    session: WriteSession,
    principal: Annotated[Principal, require("upload")],
) -> dict[str, Any]:
    subject = get_subject(session, subject_id)
    visit = visits.update_visit(session, visits.get_visit(session, subject, visit_id), body.fields())
    audit(principal, "visit.edit", subject=subject.code, visit=visit.id)
    return visits.visit_view(visit, visits.visit_trial_counts(session, subject).get(visit.id, 0))


@router.delete("/subjects/{subject_id}/visits/{visit_id}", status_code=204, responses=responses(409))
def remove_visit(
    subject_id: str,
    visit_id: VisitId,
    session: WriteSession,
    principal: Annotated[Principal, require("admin")],
) -> None:
    """An empty visit only (409 while it has trials: move or delete them first)."""
    subject = get_subject(session, subject_id)
    visits.delete_visit(session, principal, subject, visits.get_visit(session, subject, visit_id))


def _edited(session: Session, trial: Trial) -> dict[str, Any]:
    return {
        "trial_id": trial.id,
        "subject_id": session.get_one(Subject, trial.subject_id).code,
        "visit_id": trial.visit_id,
        "kind": trial.kind,
    }


@router.patch("/trials/{trial_id}", response_model=TrialEdited, tags=["trials"])
def patch_trial(
    trial_id: VisitId,
    body: TrialPatch,
    session: WriteSession,
    principal: Annotated[Principal, require("upload")],
) -> dict[str, Any]:
    trial = get_trial(session, trial_id)
    target = get_subject(session, body.subject_id) if body.subject_id else None
    visits.edit_trial(session, trial, kind=body.kind, visit_id=body.visit_id, subject=target)
    view = _edited(session, trial)
    audit(
        principal,
        "trial.edit",
        trial=trial.id,
        subject=view["subject_id"],
        visit=trial.visit_id,
        kind=trial.kind,
    )
    return view


@router.delete("/trials/{trial_id}", status_code=204, tags=["trials"])
def remove_trial(
    trial_id: VisitId, session: WriteSession, principal: Annotated[Principal, require("admin")]
) -> None:
    visits.delete_trial(session, principal, get_trial(session, trial_id))


@router.get("/deletions")
def get_deletions(
    session: ReadSession,
    principal: Annotated[Principal, require("admin")],
    limit: Annotated[int, Query(ge=1, le=1000)] = 200,
) -> list[dict[str, Any]]:
    """The trail of deletes, newest first: kind, subject code, what went (with file hashes), who."""
    return [
        {
            "deletion_id": d.id,
            "kind": d.kind,
            "subject_id": d.subject_code,
            "detail": d.detail,
            "token_id": d.token_id,
            "role": d.role,
            "created_at": iso_utc(d.created_at),
        }
        for d in visits.list_deletions(session, limit)
    ]
