"""Subjects: POST /subjects, GET /subjects, GET /subjects/{id}."""
from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query

from gaitlab.app.db.models import iso_utc
from gaitlab.app.api.deps import ReadSession, WriteSession, require
from gaitlab.app.api.problems import responses
from gaitlab.app.api.schemas import SubjectCreated, SubjectIn, SubjectList, SubjectOut
from gaitlab.app.services.fits import subject_fits
from gaitlab.app.core.security import Principal, audit
from gaitlab.app.services.subjects import create_subject, get_subject, list_subjects, subject_trials, subject_view
from gaitlab.app.services.trials import trial_view

router = APIRouter(tags=["subjects"], responses=responses(400, 401, 403, 422))


@router.post("/subjects", status_code=201, response_model=SubjectCreated,
             responses=responses(409))
def post_subject(body: SubjectIn, session: WriteSession,
                 principal: Annotated[Principal, require("upload")]) -> dict:
    document = body.model_dump(mode="json", by_alias=True, exclude_none=True)
    subject = create_subject(session, document)
    audit(principal, "subject.create", subject=subject.code)
    return {"id": subject.code}


def _full_view(session, subject) -> dict:
    view = subject_view(subject)
    view["trials"] = [{k: v for k, v in trial_view(session, t, subject.code, with_result=False)
                       .items() if k in ("trial_id", "sha256", "kind", "state")}
                      for t in subject_trials(session, subject, with_result=False)]
    view["fits"] = [{"fit_id": f.id, "model": f.model, "created_at": iso_utc(f.created_at)}
                    for f in subject_fits(session, subject, with_document=False)]
    return view


@router.get("/subjects", response_model=SubjectList)
def get_subjects(session: ReadSession, principal: Annotated[Principal, require("read")],
                 limit: Annotated[int, Query(ge=1, le=1000)] = 100,
                 offset: Annotated[int, Query(ge=0, le=2**31)] = 0) -> dict:
    subjects = list_subjects(session, limit=limit, offset=offset)
    return {"subjects": [_full_view(session, s) for s in subjects], "limit": limit,
            "offset": offset}


@router.get("/subjects/{subject_id}", response_model=SubjectOut, responses=responses(404))
def get_one_subject(subject_id: str, session: ReadSession,
                    principal: Annotated[Principal, require("read")]) -> dict:
    return _full_view(session, get_subject(session, subject_id))
