"""The export buttons' routes for signed-in browsers (the API's GET /trials/{id}/export and
GET /subjects/{id}/visits/{visit_id}/export take a Bearer token; these take the session cookie):

    GET /web/subjects/{code}/visits/{visit_id}/export?format=pdf|csv|table-csv|png|svg&normal=KEY
    GET /web/trials/{trial_id}/export?format=csv|table-csv|c3d|trc|mot|pdf|png|svg&normal=KEY

Files come from `gaitlab.app.services.exports` (the same as the API's); each download is audited
with `via=web`. Reading needs `read`, as on the API.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from fastapi import APIRouter, Request
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import Response

from gaitlab.app.core.errors import BadRequest, status_of
from gaitlab.app.core.security import Principal, audit
from gaitlab.app.core.storage import storage_for
from gaitlab.app.web.access import PageRoute, WebUser, render
from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.normative.sets import AVAILABLE_SETS

if TYPE_CHECKING:
    from gaitlab.app.services.exports import ExportFile

router = APIRouter(prefix="/web", include_in_schema=False, route_class=PageRoute)
VISIT_FORMATS = ("pdf", "csv", "table-csv", "png", "svg")
TRIAL_FORMATS = ("csv", "table-csv", "c3d", "trc", "mot", "pdf", "png", "svg")


def _normal(key: str | None) -> str | None:
    return key if key in AVAILABLE_SETS else None


def _file(found: ExportFile) -> Response:
    return Response(
        found.data,
        media_type=found.media_type,
        headers={
            "Content-Disposition": f'attachment; filename="{found.filename}"',
            "Cache-Control": "no-store",
        },
    )


def _refused(request: Request, principal: Principal, error: GaitlabError) -> Response:
    return render(
        request,
        "error.html",
        {"principal": principal, "title": "Export not made", "detail": str(error)},
        status_of(error),
    )


def _read(request: Request, build: Callable[..., ExportFile], *args: Any) -> ExportFile:
    with request.app.state.db.read() as session:
        return build(session, *args)


@router.get("/subjects/{code}/visits/{visit_id}/export")
async def visit_download(
    request: Request,
    code: str,
    visit_id: int,
    principal: WebUser,
    format: str = "pdf",
    normal: str | None = None,
) -> Response:
    if format not in VISIT_FORMATS:
        return _refused(request, principal, BadRequest(f"a visit exports as {', '.join(VISIT_FORMATS)}"))
    from gaitlab.app.services.exports import visit_export  # noqa: PLC0415 — defers reportlab, matplotlib and the export pipeline to the first export

    try:
        found = await run_in_threadpool(_read, request, visit_export, code, visit_id, format, _normal(normal))
    except GaitlabError as error:
        return _refused(request, principal, error)
    audit(principal, "visit.export", via="web", subject=code, visit=visit_id, format=format)
    return _file(found)


@router.get("/trials/{trial_id}/export")
async def trial_download(
    request: Request, trial_id: int, principal: WebUser, format: str = "csv", normal: str | None = None
) -> Response:
    if format not in TRIAL_FORMATS:
        return _refused(request, principal, BadRequest(f"a trial exports as {', '.join(TRIAL_FORMATS)}"))
    from gaitlab.app.services.exports import trial_export  # noqa: PLC0415 — defers reportlab, matplotlib and the export pipeline to the first export

    storage = storage_for(request.app.state.settings)
    try:
        found = await run_in_threadpool(
            _read, request, trial_export, storage, trial_id, format, _normal(normal)
        )
    except GaitlabError as error:
        return _refused(request, principal, error)
    audit(principal, "trial.export", via="web", trial=trial_id, format=format)
    return _file(found)
