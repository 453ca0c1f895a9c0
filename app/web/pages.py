"""The clinician's HTML pages, under /web (docs/web.md); the record pages are in `records`.

    GET  /web                       → the subjects list (or the sign-in page)
    GET  /web/sign-in, POST         sign in with an API token → signed session cookie (audited)
    POST /web/sign-out              clear the cookie (audited)
    GET  /web/subjects?q=           searchable list: trials by state, fits, running fit jobs
    GET  /web/subjects/{code}       report (?visit=, ?compare=, ?trial=, ?fit=, ?normal=): the visit's
                                    clinical summary, a second visit overlaid, the model-fit detail
    POST /web/subjects/{code}/fits  ask for a fit (roles with `fit`) → its progress page
    GET  /web/cohort                cohort report: Tables 6.1–6.3, 6.5, Figures 6.15–6.17
    GET  /web/normal-sets, POST     the normal sets; an admin builds a lab's own from subjects' trials
    GET  /web/jobs/{id}, /web/jobs/{id}.json   job progress (the page polls the JSON)
    GET  /web/static/{name}         the shipped CSS/JS (nothing is fetched from elsewhere)

Sign-in and roles are the dependencies of `gaitlab.app.web.access` (the API's permissions); every
answer gets its headers there (`PageRoute`). `subject_report_page` and `cohort_report_page` are what
the API's report routes call when the client asks for text/html.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any
from urllib.parse import quote

from fastapi import APIRouter, Request
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import HTMLResponse, JSONResponse, RedirectResponse, Response

from gaitlab.app.api.deps import failed_auth_limiter
from gaitlab.app.core.errors import NotFound, status_of
from gaitlab.app.core.security import Principal, audit
from gaitlab.app.web import data, normal_sets, session_cookie
from gaitlab.app.web.access import (
    PageRoute,
    PostingAdmin,
    PostingFitter,
    ReportReader,
    WebUser,
    page_headers,
    render,
    same_origin,
    web_principal,
)
from gaitlab.pipeline.errors import GaitlabError

HERE = Path(__file__).resolve().parent
STATIC_DIR = HERE / "static"
STATIC_TYPES = {
    ".css": "text/css; charset=utf-8",
    ".js": "text/javascript; charset=utf-8",
    ".svg": "image/svg+xml",
}
router = APIRouter(prefix="/web", include_in_schema=False, route_class=PageRoute)


def _error(
    request: Request, principal: Principal | None, status: int, title: str, detail: str
) -> HTMLResponse:
    return render(request, "error.html", {"principal": principal, "title": title, "detail": detail}, status)


def _no_subject(request: Request, principal: Principal, code: str) -> HTMLResponse:
    return _error(request, principal, 404, "No such subject", f"There is no subject with the code {code!r}.")


def _safe_next(value: str | None) -> str:
    if value and value.startswith("/web/") and not value.startswith("//") and "\\" not in value:
        return value
    return "/web/subjects"


@router.get("")
@router.get("/")
def home() -> Response:
    return RedirectResponse("/web/subjects", status_code=303)


def _sign_in_page(request: Request, next_url: str, error: str | None = None, status: int = 200) -> Response:
    return render(
        request,
        "sign_in.html",
        {
            "principal": None,
            "next_url": next_url,
            "error": error,
            "max_age_h": session_cookie.SESSION_MAX_AGE_S // 3600,
        },
        status,
    )


@router.get("/sign-in", response_class=HTMLResponse)
def sign_in_form(request: Request, next: str | None = None) -> Response:
    return _sign_in_page(request, _safe_next(next))


@router.post("/sign-in", response_class=HTMLResponse)
async def sign_in(request: Request) -> Response:
    form = await request.form()
    token, next_url = str(form.get("token") or "").strip(), _safe_next(str(form.get("next") or ""))
    if not same_origin(request):
        return _error(request, None, 403, "Not allowed", "Sign in from this server's own page.")
    limiter, client = failed_auth_limiter(request), request.client.host if request.client else "-"
    principal = None
    if not limiter.blocked(client):
        with request.app.state.db.read() as session:
            principal = data.principal_for_secret(session, token)
        if principal is None:
            limiter.failed(client, "/web/sign-in")
    if principal is None:
        return _sign_in_page(
            request,
            next_url,
            "That token is unknown or revoked, or has expired (or too many "
            "wrong tokens came from this address: wait a minute). Check it, or ask an admin "
            "for a new one.",
            401,
        )
    audit(principal, "web.sign_in", via="web")
    response = RedirectResponse(next_url, status_code=303)
    session_cookie.issue(request, response, principal.token_id)  # a server-side session
    return response


@router.post("/sign-out")
def sign_out(request: Request) -> Response:
    principal = web_principal(request)
    if principal is not None:
        audit(principal, "web.sign_out", via="web")
    response = RedirectResponse("/web/sign-in", status_code=303)
    session_cookie.end(request, response)  # the session row goes: a replayed cookie is dead
    return response


@router.get("/subjects", response_class=HTMLResponse)
def subjects_page(
    request: Request, principal: WebUser, q: str = "", limit: int = 1000, done: str = ""
) -> Response:
    limit = max(1, min(limit, 5000))
    with request.app.state.db.read() as session:
        listing = data.subject_listing(session, q.strip()[:64], limit)
    more = (
        f"/web/subjects?q={quote(q)}&limit={limit * 2}"
        if listing["total"] > len(listing["subjects"])
        else None
    )
    return render(
        request,
        "subjects.html",
        {
            "principal": principal,
            "q": q,
            "more_url": more,
            "done": done[:200],
            "shown": len(listing["subjects"]),
            **listing,
        },
    )


@router.get("/subjects/{code}", response_class=HTMLResponse)
def subject_page(request: Request, code: str, principal: ReportReader) -> Response:
    return _report(request, code, principal)


def subject_report_page(request: Request, code: str, *, principal: Principal) -> Response:
    """The subject report page for the API's GET /subjects/{id}/report with Accept: text/html."""
    started = time.perf_counter()
    if not principal.can("read_reports"):
        return page_headers(
            _error(request, principal, 403, "Not allowed", "This role may not read reports."), started
        )
    return page_headers(_report(request, code, principal), started)


def printed_minute() -> int:
    """The minute the page prints as its time of making (part of the page cache's key)."""
    return int(time.time() // 60)


def _report(request: Request, code: str, principal: Principal) -> Response:
    """The page, from the app's cache of page bytes while its stamp (data.subject_report_stamp),
    the query, the viewer's role and name and the printed minute are unchanged: making it (the
    pooled curves and SVG charts) costs ~50 ms of CPU, answering from the cache ~2 ms."""
    app = request.app
    choice = data.ReportChoice.from_query(request.query_params)
    data_dir = app.state.settings.data_dir
    with app.state.db.snapshot() as session:
        try:
            stamp = data.subject_report_stamp(session, code, data_dir)
        except NotFound:
            return _no_subject(request, principal, code)
        key = (code, stamp, choice, principal.role, principal.name, printed_minute())
        body = app.state.subject_pages.get(key)
        if body is not None:
            return HTMLResponse(body)
        context = data.subject_report_context(session, code, choice, data_dir)
    if context is None:
        return _no_subject(request, principal, code)
    context.update(principal=principal, can_upload=principal.can("upload"), can_fit=principal.can("fit"))
    response = render(request, "subject_report.html", context)
    app.state.subject_pages.put(key, bytes(response.body))
    return response


@router.post("/subjects/{code}/fits", response_class=HTMLResponse)
async def ask_for_fit(request: Request, code: str, principal: PostingFitter) -> Response:
    """Queue a fit of the subject (the API's POST /subjects/{id}/fits) and show its progress."""
    form = await request.form()
    model, trial_id = str(form.get("model") or "sum"), data.int_or_none(form.get("trial_id"))
    try:
        job_id = await run_in_threadpool(
            data.request_fit, request.app, code, model, trial_id, principal.token_id
        )
    except GaitlabError as error:
        return _error(request, principal, status_of(error), "Fit refused", str(error))
    audit(principal, "fit.request", via="web", subject=code, model=model, trial=trial_id, job=job_id)
    return RedirectResponse(f"/web/jobs/{job_id}", status_code=303)


@router.get("/cohort", response_class=HTMLResponse)
def cohort_page(request: Request, principal: ReportReader) -> Response:
    with request.app.state.db.read() as session:
        context = data.cohort_context(session)
    return render(request, "cohort.html", {"principal": principal, **context})


def cohort_report_page(
    request: Request, report: dict[str, Any] | None = None, *, principal: Principal
) -> Response:
    """The cohort page for GET /cohort/report with Accept: text/html (the page recomputes its
    tables from the same stored fit documents)."""
    started = time.perf_counter()
    if not principal.can("read_reports"):
        return page_headers(
            _error(request, principal, 403, "Not allowed", "This role may not read reports."), started
        )
    return page_headers(cohort_page(request, principal), started)


def _normal_sets_page(
    request: Request, principal: Principal, error: str | None = None, status: int = 200
) -> Response:
    sets = data.available_normal_sets(request.app.state.settings.data_dir)
    return render(request, "normal_sets.html", {"principal": principal, "sets": sets, "error": error}, status)


@router.get("/normal-sets", response_class=HTMLResponse)
def normal_sets_page(request: Request, principal: WebUser) -> Response:
    return _normal_sets_page(request, principal)


@router.post("/normal-sets", response_class=HTMLResponse)
async def build_normal_set(request: Request, principal: PostingAdmin) -> Response:
    """Build a lab normal set from healthy subjects' trials (admin only)."""
    form = await request.form()
    codes = [c for c in str(form.get("subjects") or "").replace(",", " ").split() if c]
    key, title = str(form.get("key") or "").strip(), str(form.get("title") or "").strip()[:120]
    try:
        with request.app.state.db.read() as session:
            normal = normal_sets.build_lab_set(session, codes, key, title)
        normal_sets.save_lab_set(request.app.state.settings.data_dir, normal)
    except GaitlabError as error:
        return _normal_sets_page(request, principal, str(error), status_of(error))
    audit(principal, "normal_set.build", via="web", key=normal.key, subjects=len(codes))
    return RedirectResponse("/web/normal-sets", status_code=303)


@router.get("/jobs/{job_id}.json")
def job_state(request: Request, job_id: int) -> Response:
    if web_principal(request) is None:
        return JSONResponse({"detail": "signed out"}, status_code=401)
    with request.app.state.db.read() as session:
        job = data.job_view(session, job_id)
    if job is None:
        return JSONResponse({"detail": f"no job {job_id}"}, status_code=404)
    return JSONResponse(job)


@router.get("/jobs/{job_id}", response_class=HTMLResponse)
def job_page(request: Request, job_id: int, principal: WebUser) -> Response:
    with request.app.state.db.read() as session:
        job = data.job_view(session, job_id)
    if job is None:
        return _error(request, principal, 404, "No such job", f"There is no job {job_id}.")
    return render(
        request, "job.html", {"principal": principal, "job": job, "subject_code": job.get("subject_code")}
    )


@router.get("/static/{name}")
def static_file(name: str) -> Response:
    path = STATIC_DIR / name
    if "/" in name or name.startswith(".") or path.suffix not in STATIC_TYPES or not path.is_file():
        return Response("not found", status_code=404, media_type="text/plain")
    return Response(
        path.read_bytes(),
        media_type=STATIC_TYPES[path.suffix],
        headers={"Cache-Control": "public, max-age=86400"},
    )
