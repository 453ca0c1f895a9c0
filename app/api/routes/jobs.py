"""Jobs: GET /jobs/{id}, POST /jobs/{id}/cancel."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Path
from sqlalchemy.orm import Session

from gaitlab.app.api.deps import ReadSession, WriteSession, require
from gaitlab.app.api.problems import responses
from gaitlab.app.api.schemas import MAX_ID, JobOut
from gaitlab.app.core.errors import NotFound
from gaitlab.app.core.security import Principal, audit
from gaitlab.app.core.text import safe_json
from gaitlab.app.db.models import Job, iso_utc
from gaitlab.app.jobs import queue

router = APIRouter(tags=["jobs"], responses=responses(400, 401, 403, 404, 422))
CANCEL_ANY = "admin"  # the permission that may cancel another token's job
JobId = Annotated[int, Path(ge=1, le=MAX_ID)]


def job_view(job: Job) -> dict[str, Any]:
    """The job as the API shows it (text made safe, whatever an old row holds)."""
    result = job.result or None
    return safe_json(
        {
            "job_id": job.id,
            "kind": job.kind,
            "state": job.state.value,
            "attempts": job.attempts,
            "max_attempts": job.max_attempts,
            "progress": job.progress,
            "error": job.error,
            "fit_id": (result or {}).get("fit_id") if job.kind == "fit" else None,
            "result": result,
            "cancel_requested": bool(job.cancel_requested),
            "created_at": iso_utc(job.created_at),
            "started_at": iso_utc(job.started_at),
            "finished_at": iso_utc(job.finished_at),
        }
    )


def _job(session: Session, job_id: int) -> Job:
    job = queue.get(session, job_id)
    if job is None:
        raise NotFound(f"no job {job_id}")
    return job


@router.get("/jobs/{job_id}", response_model=JobOut)
def get_job(
    job_id: JobId, session: ReadSession, principal: Annotated[Principal, require("read")]
) -> dict[str, Any]:
    return job_view(_job(session, job_id))


@router.post("/jobs/{job_id}/cancel", response_model=JobOut)
def cancel_job(
    job_id: JobId, session: WriteSession, principal: Annotated[Principal, require("fit")]
) -> dict[str, Any]:
    """Cancel a queued job at once, or ask a running one to stop; finished jobs are unchanged.
    Only the token that asked for the job, or an admin, may cancel it (403 otherwise)."""
    job = queue.cancel(session, job_id, by_token_id=None if principal.can(CANCEL_ANY) else principal.token_id)
    audit(principal, "job.cancel", job=job_id)
    if job is None:
        raise NotFound(f"no job {job_id}")
    return job_view(job)
