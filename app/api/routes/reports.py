"""Reports: GET /subjects/{id}/report, GET /cohort/report (JSON, or the clinician's HTML page
from `gaitlab.app.web.pages` when the request's Accept prefers text/html), POST /subjects/{id}/report and
POST /cohort/report (store a snapshot through the job queue)."""

from __future__ import annotations

from typing import Annotated, Any
from urllib.parse import quote

from fastapi import APIRouter, Depends, FastAPI, HTTPException, Request, Response
from fastapi.concurrency import run_in_threadpool

from gaitlab.app.api.deps import ReadSession, SettingsDep, WriteSession, require
from gaitlab.app.api.problems import Responses, responses
from gaitlab.app.api.schemas import JobAccepted
from gaitlab.app.core.security import Principal
from gaitlab.app.jobs.kinds import COHORT_REPORT, SUBJECT_REPORT, CohortReportJob, SubjectReportJob
from gaitlab.app.services.reports import (
    cohort_report,
    subject_report_json,
    subject_report_version,
)
from gaitlab.app.services.subjects import get_subject
from gaitlab.app.web import pages

router = APIRouter(tags=["reports"], responses=responses(400, 401, 403, 422))
HTML_RESPONSE: Responses = {
    200: {
        "content": {"application/json": {}, "text/html": {}},
        "description": "the report (JSON, or HTML for Accept: text/html)",
    },
    303: {
        "description": "a browser (Accept: text/html) without a token: the same "
        "report's page under /web, which signs it in"
    },
}


def prefers_html(request: Request) -> bool:
    """True when Accept ranks text/html above application/json (q-values respected)."""
    ranks: dict[str, float] = {}
    for part in request.headers.get("accept", "").split(","):
        media, *params = [p.strip() for p in part.split(";")]
        q = 1.0
        for param in params:
            if param.startswith("q="):
                try:
                    q = float(param[2:])
                except ValueError:
                    q = 0.0
        ranks[media.lower()] = max(q, ranks.get(media.lower(), 0.0))
    html = ranks.get("text/html", 0.0)
    return html > 0 and html > max(ranks.get("application/json", 0.0), ranks.get("*/*", 0.0) - 1e-9)


async def send_browsers_to_pages(request: Request) -> None:
    """A browser (Accept prefers text/html) that sends no bearer token is signed in by cookie on
    the /web pages, not here: 303 to the same report under /web (which asks it to sign in)."""
    if prefers_html(request) and not request.headers.get("authorization", "").strip():
        page = (
            "/web/cohort"
            if request.url.path == "/cohort/report"
            else "/web/subjects/" + quote(request.path_params["subject_id"], safe="")
        )
        raise HTTPException(303, "the clinician's page is under /web", headers={"Location": page})


BrowserRedirect = Annotated[None, Depends(send_browsers_to_pages)]


@router.get(
    "/subjects/{subject_id}/report",
    responses={
        **HTML_RESPONSE,
        **responses(404),
        304: {"description": "If-None-Match named the report's current ETag"},
    },
)
async def get_subject_report(
    subject_id: str,
    request: Request,
    _browser: BrowserRedirect,
    principal: Annotated[Principal, require("read_reports")],
) -> Response:
    """The JSON report carries an ETag that changes whenever a trial, a trial's processing or a
    fit of the subject changes; send it back in If-None-Match to get 304 while it has not."""
    if prefers_html(request):
        return await run_in_threadpool(_subject_page, request, subject_id, principal)
    known = if_none_match(request)
    app = request.app
    # SQLite: while nothing has been committed since the cached answer was made, it is current —
    # answered here on the event loop, without a thread hop or a query (Database.change_stamp).
    kept = app.state.fresh_reports.get(subject_id)
    if kept is None or kept[0] is None or kept[0] != app.state.db.change_stamp():
        kept = await run_in_threadpool(_subject_json, app, subject_id)
        app.state.fresh_reports.put(subject_id, kept)
    _, version, body = kept
    headers = {"ETag": f'"{version}"'}
    if version in known or "*" in known:
        return Response(status_code=304, headers=headers)
    return Response(body, media_type="application/json", headers=headers)


def _subject_json(app: FastAPI, subject_id: str) -> tuple[int | None, str, bytes]:
    """(the database's change stamp read before the snapshot, the version, the JSON bytes)."""
    stamp = app.state.db.change_stamp()
    with app.state.db.snapshot() as session:
        version, body = subject_report_json(session, subject_id, app.state.subject_reports)
    assert body is not None  # no `unless`: the bytes always come back
    return stamp, version, body


def _subject_page(request: Request, subject_id: str, principal: Principal) -> Response:
    return pages.subject_report_page(request, subject_id, principal=principal)


def if_none_match(request: Request) -> frozenset[str]:
    """The entity tags of If-None-Match without quotes (weak ones compare equal, RFC 9110 13.1.2)."""
    header = request.headers.get("if-none-match", "")
    return frozenset(tag.strip().removeprefix("W/").strip('"') for tag in header.split(",") if tag.strip())


@router.get("/cohort/report", response_model=None, responses=HTML_RESPONSE)
def get_cohort_report(
    request: Request,
    _browser: BrowserRedirect,
    session: ReadSession,
    principal: Annotated[Principal, require("read_reports")],
) -> Response | dict[str, Any]:
    report = cohort_report(session)
    return pages.cohort_report_page(request, report, principal=principal) if prefers_html(request) else report


@router.post(
    "/subjects/{subject_id}/report", status_code=202, response_model=JobAccepted, responses=responses(404)
)
def post_subject_report(
    subject_id: str,
    session: WriteSession,
    settings: SettingsDep,
    principal: Annotated[Principal, require("read_reports")],
) -> dict[str, Any]:
    subject = get_subject(session, subject_id)
    job, _ = SUBJECT_REPORT.enqueue(
        session,
        SubjectReportJob(subject_id=subject.id),
        max_attempts=settings.max_attempts,
        owner_token_id=principal.token_id,
        # the same report version: the same job, one snapshot
        idempotency_key=SUBJECT_REPORT.name + ":" + subject_report_version(session, subject.code),
    )
    return {"job_id": job.id}


@router.post("/cohort/report", status_code=202, response_model=JobAccepted)
def post_cohort_report(
    session: WriteSession, settings: SettingsDep, principal: Annotated[Principal, require("read_reports")]
) -> dict[str, Any]:
    job, _ = COHORT_REPORT.enqueue(
        session, CohortReportJob(), max_attempts=settings.max_attempts, owner_token_id=principal.token_id
    )
    return {"job_id": job.id}
