"""Fits: POST /subjects/{id}/fits → 202 {job_id} (idempotent), GET /fits/{id}."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Path

from gaitlab.app.api.deps import ReadSession, SettingsDep, WriteSession, require
from gaitlab.app.api.problems import responses
from gaitlab.app.api.schemas import MAX_ID, FitRequest, JobAccepted
from gaitlab.app.core.security import Principal, audit
from gaitlab.app.services.fits import fit_view, get_fit, request_fit
from gaitlab.app.services.subjects import get_subject

router = APIRouter(tags=["fits"], responses=responses(400, 401, 403, 404, 422))


@router.post(
    "/subjects/{subject_id}/fits", status_code=202, response_model=JobAccepted, responses=responses(409, 429)
)
def post_fit(
    subject_id: str,
    body: FitRequest,
    session: WriteSession,
    settings: SettingsDep,
    principal: Annotated[Principal, require("fit")],
) -> dict[str, Any]:
    """Ask for a fit; the same inputs, parameters and code version give the same job."""
    subject = get_subject(session, subject_id)
    job, _ = request_fit(
        session,
        subject,
        model=body.model,
        trial_id=body.trial_id,
        seed=body.seed,
        max_attempts=settings.max_attempts,
        owner_token_id=principal.token_id,
    )
    audit(principal, "fit.request", subject=subject.code, job=job.id, model=body.model)
    return {"job_id": job.id}


@router.get("/fits/{fit_id}", response_model=dict, responses=responses(404))
def get_one_fit(
    fit_id: Annotated[int, Path(ge=1, le=MAX_ID)],
    session: ReadSession,
    principal: Annotated[Principal, require("read_reports")],
) -> dict[str, Any]:
    """The stored gaitlab.fit.v1 document (plus `fit_id` and `provenance`); needs
    `read_reports` like the reports it feeds (an uploader may ask for a fit, not read it)."""
    return fit_view(get_fit(session, fit_id))
