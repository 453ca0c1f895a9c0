"""Trials: POST /subjects/{id}/trials (multipart `file`), GET /trials/{id},
POST /trials/{id}/reprocess.

The upload is streamed to a temporary file (never held in memory whole), checked (format from the
content, C3D length against its header, size limit), then renamed into the content-addressed
store; only then are the trial row and its processing job written, in one transaction.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from fastapi import APIRouter, Path, Query, Request
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import JSONResponse
from starlette.datastructures import UploadFile

from gaitlab.app.api.deps import (
    DatabaseDep,
    ReadSession,
    SettingsDep,
    WriteSession,
    require,
)
from gaitlab.app.api.problems import responses
from gaitlab.app.api.schemas import MAX_ID, TrialAccepted, TrialOut, TrialReprocessing
from gaitlab.app.core.errors import Unprocessable, UnsupportedMediaType
from gaitlab.app.core.security import Principal, audit
from gaitlab.app.core.storage import StoredFile, storage_for
from gaitlab.app.db.engine import Database
from gaitlab.app.db.models import Subject
from gaitlab.app.services.subjects import get_subject
from gaitlab.app.services.trials import (
    add_trial,
    check_file_name,
    get_trial,
    reprocess_trial,
    store_upload,
    trial_state,
    trial_view,
)
from gaitlab.app.services.visits import check_visit, place_upload

router = APIRouter(tags=["trials"], responses=responses(400, 401, 403, 404, 422))

UPLOAD_BODY = {
    "requestBody": {
        "required": True,
        "content": {
            "multipart/form-data": {
                "schema": {
                    "type": "object",
                    "required": ["file"],
                    "properties": {
                        "file": {
                            "type": "string",
                            "format": "binary",
                            "description": "a C3D file or a Vicon Nexus CSV export",
                        }
                    },
                }
            }
        },
    }
}


async def _upload_file(request: Request) -> UploadFile:
    content_type = request.headers.get("content-type", "")
    if not content_type.lower().startswith("multipart/form-data"):
        raise UnsupportedMediaType(
            "send the trial as multipart/form-data with the file in the "
            f"field 'file' (got content type {content_type[:60]!r})"
        )
    form = await request.form(max_files=1, max_fields=4)
    upload = form.get("file")
    if not isinstance(upload, UploadFile):
        raise Unprocessable("the multipart body has no file in the field 'file'")
    return upload


@router.post(
    "/subjects/{subject_id}/trials",
    status_code=201,
    response_model=TrialAccepted,
    openapi_extra=UPLOAD_BODY,
    responses={
        200: {"description": "this file was uploaded before: the same trial", "model": TrialAccepted},
        **responses(409, 413, 415),
    },
)
async def post_trial(
    subject_id: str,
    request: Request,
    db: DatabaseDep,
    settings: SettingsDep,
    principal: Annotated[Principal, require("upload")],
    kind: Annotated[Literal["static", "walk"], Query()] = "walk",
    visit_id: Annotated[
        int | None,
        Query(ge=1, le=MAX_ID, description="the visit (default: the file's date, else the latest)"),
    ] = None,
) -> JSONResponse:
    subject = await run_in_threadpool(_subject, db, subject_id)
    await run_in_threadpool(check_visit, db, subject, visit_id)
    upload = await _upload_file(request)
    try:
        name = check_file_name(upload.filename)
        storage = storage_for(settings)
        stored, fmt = await run_in_threadpool(store_upload, storage, upload.file, settings)
    finally:
        await upload.close()
    body, created = await run_in_threadpool(
        _record, db, subject, stored, fmt, kind, name, settings.max_attempts, principal.token_id
    )
    body["visit_id"] = await run_in_threadpool(
        place_upload, db, storage, subject.code, body["trial_id"], visit_id
    )
    audit(
        principal,
        "trial.upload",
        subject=subject.code,
        trial=body["trial_id"],
        new=created,
        visit=body["visit_id"],
    )
    return JSONResponse(body, status_code=201 if created else 200)


def _subject(db: Database, code: str) -> Subject:
    with db.read() as session:
        return get_subject(session, code)


def _record(
    db: Database,
    subject: Subject,
    stored: StoredFile,
    fmt: str,
    kind: str,
    name: str,
    max_attempts: int,
    owner: int | None,
) -> tuple[dict[str, Any], bool]:
    with db.write() as session:
        upload = add_trial(session, subject, stored, fmt, kind, name, max_attempts, owner_token_id=owner)
        state, _ = trial_state(session, upload.trial)
        return {"trial_id": upload.trial.id, "sha256": upload.trial.sha256, "state": state}, upload.created


TrialId = Annotated[int, Path(ge=1, le=MAX_ID)]


@router.get("/trials/{trial_id}", response_model=TrialOut, responses=responses(404))
def get_one_trial(
    trial_id: TrialId, session: ReadSession, principal: Annotated[Principal, require("read")]
) -> dict[str, Any]:
    """The trial, its state and provenance; its processed document (`result`, the curves) only
    for roles with `read_reports` (an uploader sees state and errors, not patient curves)."""
    trial = get_trial(session, trial_id)
    subject = session.get_one(Subject, trial.subject_id)  # a trial's subject (foreign key)
    curves = principal.can("read_reports")
    view = trial_view(session, trial, subject.code, with_result=curves)
    if not curves:
        view["provenance"] = None
    return view


@router.post(
    "/trials/{trial_id}/reprocess",
    status_code=202,
    response_model=TrialReprocessing,
    responses=responses(404, 409, 429),
)
def post_reprocess(
    trial_id: TrialId,
    session: WriteSession,
    settings: SettingsDep,
    principal: Annotated[Principal, require("upload")],
) -> dict[str, Any]:
    """Process a trial again whose processing failed or was cancelled (409 otherwise)."""
    trial = get_trial(session, trial_id)
    job = reprocess_trial(session, trial, settings.max_attempts, owner_token_id=principal.token_id)
    audit(principal, "trial.reprocess", trial=trial.id, job=job.id)
    return {"trial_id": trial.id, "job_id": job.id, "state": "queued"}
