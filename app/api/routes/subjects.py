"""Subjects: POST /subjects, GET /subjects, GET /subjects/{id}, PATCH /subjects/{id} (correct it),
DELETE /subjects/{id} (admin: with its visits, trials and fits; the trail stays in `deletions`)."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Query
from pydantic import BaseModel
from sqlalchemy.orm import Session

from gaitlab.app.api.deps import ReadSession, WriteSession, require
from gaitlab.app.api.problems import responses
from gaitlab.app.api.schemas import SubjectCreated, SubjectIn, SubjectList, SubjectOut, SubjectPatch
from gaitlab.app.core.security import Principal, audit
from gaitlab.app.db.models import Subject, iso_utc
from gaitlab.app.services.fits import subject_fits
from gaitlab.app.services.subjects import (
    create_subject,
    get_subject,
    list_subjects,
    subject_trials,
    subject_view,
    update_subject,
)
from gaitlab.app.services.trials import trial_view
from gaitlab.app.services.visits import delete_subject, list_visits, visit_trial_counts, visit_view

router = APIRouter(tags=["subjects"], responses=responses(400, 401, 403, 422))


class SubjectDeleted(BaseModel):
    id: str
    trials: list[dict[str, Any]]
    fit_ids: list[int]


@router.post("/subjects", status_code=201, response_model=SubjectCreated, responses=responses(409))
def post_subject(
    body: SubjectIn, session: WriteSession, principal: Annotated[Principal, require("upload")]
) -> dict[str, Any]:
    document = body.model_dump(mode="json", by_alias=True, exclude_none=True)
    subject = create_subject(session, document)
    audit(principal, "subject.create", subject=subject.code)
    return {"id": subject.code}


def _full_view(session: Session, subject: Subject) -> dict[str, Any]:
    view = subject_view(subject)
    view["trials"] = [
        {
            k: v
            for k, v in trial_view(session, t, subject.code, with_result=False).items()
            if k in ("trial_id", "sha256", "kind", "state")
        }
        | {"visit_id": t.visit_id}
        for t in subject_trials(session, subject, with_result=False)
    ]
    view["fits"] = [
        {"fit_id": f.id, "model": f.model, "created_at": iso_utc(f.created_at)}
        for f in subject_fits(session, subject, with_document=False)
    ]
    counts = visit_trial_counts(session, subject)
    view["visits"] = [visit_view(v, counts.get(v.id, 0)) for v in list_visits(session, subject)]
    return view


@router.get("/subjects", response_model=SubjectList)
def get_subjects(
    session: ReadSession,
    principal: Annotated[Principal, require("read")],
    limit: Annotated[int, Query(ge=1, le=1000)] = 100,
    offset: Annotated[int, Query(ge=0, le=2**31)] = 0,
) -> dict[str, Any]:
    subjects = list_subjects(session, limit=limit, offset=offset)
    return {"subjects": [_full_view(session, s) for s in subjects], "limit": limit, "offset": offset}


@router.get("/subjects/{subject_id}", response_model=SubjectOut, responses=responses(404))
def get_one_subject(
    subject_id: str, session: ReadSession, principal: Annotated[Principal, require("read")]
) -> dict[str, Any]:
    return _full_view(session, get_subject(session, subject_id))


@router.patch("/subjects/{subject_id}", response_model=SubjectOut, responses=responses(404, 409))
def patch_subject(
    subject_id: str,
    body: SubjectPatch,
    session: WriteSession,
    principal: Annotated[Principal, require("upload")],
) -> dict[str, Any]:
    changes = body.model_dump(mode="json", exclude_unset=True)
    subject = update_subject(session, get_subject(session, subject_id), changes)
    audit(
        principal,
        "subject.edit",
        subject=subject.code,
        was=subject_id,
        fields=",".join(sorted(changes)) or "-",
    )
    return _full_view(session, subject)


@router.delete("/subjects/{subject_id}", response_model=SubjectDeleted, responses=responses(404))
def remove_subject(
    subject_id: str, session: WriteSession, principal: Annotated[Principal, require("admin")]
) -> dict[str, Any]:
    """Admin only. The subject, its visits, trials, fits and stored reports go; a `deletions` row
    keeps who did it, when, and each trial's file sha256 (the files stay in the store)."""
    detail = delete_subject(session, principal, subject_id)
    return {"id": subject_id, "trials": detail["trials"], "fit_ids": detail["fit_ids"]}
