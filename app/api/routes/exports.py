"""Downloads: a trial's or a visit's clinical outputs as files.

    GET /trials/{id}/export?format=csv|table-csv|c3d|trc|mot|pdf|png|svg[&normal_set=KEY]
    GET /subjects/{id}/visits/{visit_id}/export?format=csv|table-csv|pdf|png|svg[&normal_set=KEY]
    GET /subjects/{id}/visits/{visit_id}/clinical[?normal_set=KEY]     the pooled curves + out-of-band (JSON)

`pdf` is the server-side clinical summary (application/pdf, 1–2 A4 pages plus the model-fit
appendix); csv has one row per % of the gait cycle. Reading needs `read`; each download is
audited like the API's other actions (who, what, which ids).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Annotated, Any, Literal

from fastapi import APIRouter, Path, Query
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import Response

from gaitlab.app.api.deps import ReadSession, SettingsDep, require
from gaitlab.app.api.problems import Responses, responses
from gaitlab.app.api.schemas import MAX_ID
from gaitlab.app.core.security import Principal, audit
from gaitlab.app.core.storage import Storage
from gaitlab.pipeline.normative.sets import AVAILABLE_SETS

if TYPE_CHECKING:
    from gaitlab.app.services.exports import ExportFile

router = APIRouter(tags=["exports"], responses=responses(400, 401, 403, 404, 409, 422))
Id = Annotated[int, Path(ge=1, le=MAX_ID)]
TrialFormat = Literal["csv", "table-csv", "c3d", "trc", "mot", "pdf", "png", "svg"]
VisitFormat = Literal["csv", "table-csv", "pdf", "png", "svg"]
# The set names are computed (AVAILABLE_SETS): FastAPI validates and documents the Literal built
# from them at run time; to mypy, which takes only literal Literals, a name is a str.
if TYPE_CHECKING:
    SetName = str
else:
    SetName = Literal[AVAILABLE_SETS]
NormalSet = Annotated[SetName | None, Query(description="the normal band to compare with (default: none)")]
FILE: Responses = {
    200: {
        "description": "the file",
        "content": {
            "application/pdf": {},
            "text/csv": {},
            "image/png": {},
            "image/svg+xml": {},
            "application/octet-stream": {},
            "text/plain": {},
        },
    }
}


def _download(found: ExportFile) -> Response:
    headers = {"Content-Disposition": f'attachment; filename="{found.filename}"'}
    if found.warnings:
        headers["X-Gaitlab-Warnings"] = " | ".join(found.warnings)[:1000].encode("ascii", "replace").decode()
    return Response(found.data, media_type=found.media_type, headers=headers)


@router.get("/trials/{trial_id}/export", response_class=Response, responses=FILE)
async def get_trial_export(
    trial_id: Id,
    session: ReadSession,
    settings: SettingsDep,
    principal: Annotated[Principal, require("read_reports")],
    format: Annotated[TrialFormat, Query()] = "pdf",
    normal_set: NormalSet = None,
) -> Response:
    from gaitlab.app.services.exports import trial_export  # noqa: PLC0415 — defers reportlab, matplotlib and the export pipeline to the first export

    found = await run_in_threadpool(
        trial_export, session, Storage(settings.uploads_dir), trial_id, format, normal_set
    )
    audit(principal, "trial.export", trial=trial_id, format=format)
    return _download(found)


@router.get("/subjects/{subject_id}/visits/{visit_id}/export", response_class=Response, responses=FILE)
async def get_visit_export(
    subject_id: str,
    visit_id: Id,
    session: ReadSession,
    principal: Annotated[Principal, require("read_reports")],
    format: Annotated[VisitFormat, Query()] = "pdf",
    normal_set: NormalSet = None,
) -> Response:
    from gaitlab.app.services.exports import visit_export  # noqa: PLC0415 — defers reportlab, matplotlib and the export pipeline to the first export

    found = await run_in_threadpool(visit_export, session, subject_id, visit_id, format, normal_set)
    audit(principal, "visit.export", subject=subject_id, visit=visit_id, format=format)
    return _download(found)


@router.get("/subjects/{subject_id}/visits/{visit_id}/clinical")
async def get_visit_clinical(
    subject_id: str,
    visit_id: Id,
    session: ReadSession,
    principal: Annotated[Principal, require("read_reports")],
    normal_set: NormalSet = None,
) -> dict[str, Any]:
    """Every gait cycle of the visit's processed walking trials pooled (the `clinical` block's shape,
    docs/processing.md), with the % of each curve outside the normal band when a set is given."""
    from gaitlab.app.services.exports import visit_clinical  # noqa: PLC0415 — defers reportlab, matplotlib and the export pipeline to the first export

    return await run_in_threadpool(visit_clinical, session, subject_id, visit_id, normal_set)
