"""The clinician's HTML pages, under /web (docs/web.md).

    GET  /web                       → the subjects list (or the sign-in page)
    GET  /web/sign-in, POST         sign in with an API token → signed session cookie
    POST /web/sign-out              clear the cookie
    GET  /web/subjects?q=           searchable list: trials by state, fits, running fit jobs
    GET  /web/subjects/{code}       subject report (?trial=, ?fit=, ?normal=): curves, fit, tables
    GET  /web/subjects/{code}/upload, POST /web/subjects/{code}/trials   upload (uploader/admin only)
    POST /web/subjects/{code}/fits  ask for a fit (roles with `fit`) → its progress page
    GET  /web/cohort                cohort report: Tables 6.1–6.3, 6.5, Figures 6.15–6.17
    GET  /web/normal-sets, POST     the normal sets; an admin builds a lab's own from subjects' trials
    GET  /web/jobs/{id}, /web/jobs/{id}.json   job progress (the page polls the JSON)
    GET  /web/static/{name}         the shipped CSS/JS (nothing is fetched from elsewhere)

Roles as on the API (gaitlab.app.core.security.PERMISSIONS): reports need `read_reports` (admin, clinician, ci),
uploads `upload` (admin, uploader). Signed out → 303 to the sign-in page. Every page is answered
with a strict Content-Security-Policy (self only), `Cache-Control: no-store` (patient data) and a
`Server-Timing: app;dur=<ms>` header giving the server's time for the page.
`subject_report_page` and `cohort_report_page` are what the API's report routes call when the
client asks for text/html.
"""
from __future__ import annotations

import hashlib
import time
from datetime import datetime, timezone
from pathlib import Path
from urllib.parse import quote, urlsplit

from fastapi import APIRouter, Request
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import HTMLResponse, JSONResponse, RedirectResponse, Response
from fastapi.templating import Jinja2Templates

from gaitlab.app.core.errors import status_of
from gaitlab.app.core.security import Principal
from gaitlab.app.web import data, normal_sets, session_cookie
from gaitlab.pipeline.errors import GaitlabError

HERE = Path(__file__).resolve().parent
STATIC_DIR = HERE / "static"
STATIC_TYPES = {".css": "text/css; charset=utf-8", ".js": "text/javascript; charset=utf-8",
                ".svg": "image/svg+xml"}
CSP = ("default-src 'self'; img-src 'self' data:; style-src 'self'; script-src 'self'; "
       "connect-src 'self'; font-src 'self'; object-src 'none'; base-uri 'none'; "
       "form-action 'self'; frame-ancestors 'none'")
router = APIRouter(prefix="/web", include_in_schema=False)
templates = Jinja2Templates(directory=str(HERE / "templates"))


def _static_url(name: str) -> str:
    path = STATIC_DIR / name
    digest = hashlib.sha256(path.read_bytes()).hexdigest()[:10] if path.exists() else "0"
    return f"/web/static/{name}?v={digest}"


templates.env.globals["static_url"] = _static_url


def _version() -> str:
    try:
        from gaitlab.app.core.version import code_version
        return code_version()
    except Exception:  # noqa: BLE001 - the footer must never break a page
        return "dev"


def _key(request: Request) -> str:
    state = request.app.state
    if not getattr(state, "web_session_key", None):
        state.web_session_key = session_cookie.session_key(state.settings.data_dir)
    return state.web_session_key


def web_principal(request: Request) -> Principal | None:
    """The signed-in principal from the session cookie (None when absent, bad, expired or revoked)."""
    token_id = session_cookie.read(request, _key(request))
    if token_id is None:
        return None
    with request.app.state.db.read() as session:
        return data.principal_for_token_id(session, token_id)


def _any_principal(request: Request) -> Principal | None:
    """The cookie's principal, else a Bearer token's (an API client asking the report for text/html)."""
    principal = web_principal(request)
    scheme, _, secret = request.headers.get("authorization", "").partition(" ")
    if principal is None and scheme.lower() == "bearer" and secret:
        with request.app.state.db.read() as session:
            principal = data.principal_for_secret(session, secret.strip())
    return principal


def _headers(response: Response, started: float) -> Response:
    response.headers["Content-Security-Policy"] = CSP
    response.headers["Cache-Control"] = "no-store"
    response.headers["X-Content-Type-Options"] = "nosniff"
    response.headers["Referrer-Policy"] = "same-origin"
    response.headers["X-Frame-Options"] = "DENY"
    response.headers["Server-Timing"] = f"app;dur={(time.perf_counter() - started) * 1000:.1f}"
    return response


def render(request: Request, name: str, context: dict, started: float, status: int = 200) -> HTMLResponse:
    principal = context.get("principal")
    base = {"version": _version(), "now": datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
            "can_read_reports": bool(principal and principal.can("read_reports")),
            "can_upload": bool(principal and principal.can("upload"))}
    response = templates.TemplateResponse(request, name, {**base, **context}, status_code=status)
    return _headers(response, started)


def _to_sign_in(request: Request) -> Response:
    target = request.url.path + (f"?{request.url.query}" if request.url.query else "")
    return _headers(RedirectResponse(f"/web/sign-in?next={quote(target)}", status_code=303), time.perf_counter())


def _error(request: Request, principal, status: int, title: str, detail: str, started: float) -> HTMLResponse:
    return render(request, "error.html", {"principal": principal, "title": title, "detail": detail}, started, status)


def _no_subject(request: Request, principal: Principal, code: str, started: float) -> HTMLResponse:
    return _error(request, principal, 404, "No such subject", f"There is no subject with the code {code!r}.", started)


def _forbidden(request: Request, principal: Principal, what: str, started: float) -> HTMLResponse:
    return _error(request, principal, 403, "Not allowed",
                  f"The {principal.role.value} role may not {what}. Ask your lab's administrator "
                  "for a token with a role that may.", started)


def _same_origin(request: Request) -> bool:
    """POSTs must come from our own pages (SameSite=Strict already keeps the cookie off others'):
    the browser's Sec-Fetch-Site, else the Origin header, must name this server."""
    site = request.headers.get("sec-fetch-site")
    if site is not None:
        return site in ("same-origin", "none")
    origin = request.headers.get("origin")
    if not origin or origin == "null":
        return origin is None          # a non-browser client (curl, tests) sends no Origin
    return urlsplit(origin).netloc == request.url.netloc


def _admit(request: Request, started: float, may: str | None = None, what: str = "", *,
           same_origin: bool = False, cross_origin_detail: str | None = None,
           principal: Principal | None = None, bearer: bool = False) -> Principal | Response:
    """The signed-in principal, or the response that turns the request away:
    signed out → 303 to the sign-in page; a role without the permission `may` → 403 saying that
    the role may not `what`; with `same_origin` (POSTs), a request from another site → 403 with
    `cross_origin_detail`, or when that is None the same refusal as a missing permission.
    `principal`: already known (the API's report routes); `bearer`: a Bearer token also signs in."""
    principal = principal or (_any_principal(request) if bearer else web_principal(request))
    if principal is None:
        return _to_sign_in(request)
    if may is not None and not principal.can(may):
        return _forbidden(request, principal, what, started)
    if same_origin and not _same_origin(request):
        if cross_origin_detail is None:
            return _forbidden(request, principal, what, started)
        return _error(request, principal, 403, "Not allowed", cross_origin_detail, started)
    return principal


def _safe_next(value: str | None) -> str:
    if value and value.startswith("/web/") and not value.startswith("//") and "\\" not in value:
        return value
    return "/web/subjects"


@router.get("", include_in_schema=False)
@router.get("/", include_in_schema=False)
def home(request: Request) -> Response:
    return RedirectResponse("/web/subjects", status_code=303)


@router.get("/sign-in", response_class=HTMLResponse)
def sign_in_form(request: Request, next: str | None = None) -> Response:
    started = time.perf_counter()
    return render(request, "sign_in.html", {"principal": None, "next_url": _safe_next(next),
                                            "max_age_h": session_cookie.SESSION_MAX_AGE_S // 3600}, started)


@router.post("/sign-in", response_class=HTMLResponse)
async def sign_in(request: Request) -> Response:
    started = time.perf_counter()
    form = await request.form()
    token, next_url = str(form.get("token") or "").strip(), _safe_next(str(form.get("next") or ""))
    if not _same_origin(request):
        return _error(request, None, 403, "Not allowed", "Sign in from this server's own page.", started)
    with request.app.state.db.read() as session:
        principal = data.principal_for_secret(session, token)
    if principal is None:
        return render(request, "sign_in.html", {
            "principal": None, "next_url": next_url, "max_age_h": session_cookie.SESSION_MAX_AGE_S // 3600,
            "error": "That token is unknown or revoked. Check it, or ask an admin for a new one."}, started, 401)
    response = RedirectResponse(next_url, status_code=303)
    session_cookie.issue(response, _key(request), principal.token_id, secure=request.url.scheme == "https")
    return _headers(response, started)


@router.post("/sign-out")
def sign_out(request: Request) -> Response:
    response = RedirectResponse("/web/sign-in", status_code=303)
    session_cookie.clear(response)
    return _headers(response, time.perf_counter())


@router.get("/subjects", response_class=HTMLResponse)
def subjects_page(request: Request, q: str = "", limit: int = 1000) -> Response:
    started = time.perf_counter()
    principal = _admit(request, started)
    if isinstance(principal, Response):
        return principal
    limit = max(1, min(limit, 5000))
    with request.app.state.db.read() as session:
        listing = data.subject_listing(session, q.strip()[:64], limit)
    more = f"/web/subjects?q={quote(q)}&limit={limit * 2}" if listing["total"] > len(listing["subjects"]) else None
    return render(request, "subjects.html", {"principal": principal, "q": q, "more_url": more,
                                             "shown": len(listing["subjects"]), **listing}, started)


@router.get("/subjects/{code}", response_class=HTMLResponse)
def subject_page(request: Request, code: str, trial: int | None = None, fit: int | None = None,
                 normal: str = data.DEFAULT_NORMAL) -> Response:
    return subject_report_page(request, code, trial_id=trial, fit_id=fit, normal_key=normal)


def subject_report_page(request: Request, subject: str | dict, *, principal: Principal | None = None,
                        trial_id: int | None = None, fit_id: int | None = None,
                        normal_key: str | None = None) -> Response:
    """The subject report page; `subject` is the subject's code, or the JSON report
    (`gaitlab.app.services.reports.subject_report`) when GET /subjects/{id}/report hands over for Accept: text/html."""
    started = time.perf_counter()
    subject_id = subject["subject"]["id"] if isinstance(subject, dict) else subject
    principal = _admit(request, started, "read_reports", "read subject reports", principal=principal, bearer=True)
    if isinstance(principal, Response):
        return principal
    query = request.query_params
    trial_id = trial_id if trial_id is not None else _int(query.get("trial"))
    fit_id = fit_id if fit_id is not None else _int(query.get("fit"))
    normal_key = normal_key or query.get("normal") or data.DEFAULT_NORMAL
    with request.app.state.db.read() as session:
        context = data.subject_report_context(session, subject_id, trial_id, fit_id, normal_key,
                                              request.app.state.settings.data_dir)
    if context is None:
        return _no_subject(request, principal, subject_id, started)
    context.update(principal=principal, can_upload=principal.can("upload"), can_fit=principal.can("fit"))
    return render(request, "subject_report.html", context, started)


def _int(value) -> int | None:
    try:
        return int(value) if value not in (None, "") else None
    except ValueError:
        return None


@router.get("/subjects/{code}/upload", response_class=HTMLResponse)
def upload_page(request: Request, code: str, uploaded: int | None = None) -> Response:
    """The upload form and the subject's trials with their processing state (uploader/admin)."""
    started = time.perf_counter()
    principal = _admit(request, started, "upload", "upload trials")
    if isinstance(principal, Response):
        return principal
    with request.app.state.db.read() as session:
        context = data.upload_context(session, code)
    if context is None:
        return _no_subject(request, principal, code, started)
    message = f"Trial {uploaded} received; it is processed in the background." if uploaded else None
    return render(request, "upload.html", {"principal": principal, "message": message, **context}, started)


@router.post("/subjects/{code}/trials", response_class=HTMLResponse)
async def upload_trial(request: Request, code: str) -> Response:
    started = time.perf_counter()
    principal = _admit(request, started, "upload", "upload trials", same_origin=True,
                       cross_origin_detail="Upload from this server's own page.")
    if isinstance(principal, Response):
        return principal
    form = await request.form()
    upload, kind = form.get("file"), str(form.get("kind") or "walk")
    try:
        trial_id = await run_in_threadpool(data.store_upload, request.app, code, upload, kind)
    except GaitlabError as error:
        return _error(request, principal, status_of(error), "Upload refused", str(error), started)
    finally:
        if hasattr(upload, "close"):
            await upload.close()
    target = f"/web/subjects/{quote(code)}/upload?uploaded={trial_id}"
    return _headers(RedirectResponse(target, status_code=303), started)


@router.post("/subjects/{code}/fits", response_class=HTMLResponse)
async def ask_for_fit(request: Request, code: str) -> Response:
    """Queue a fit of the subject (the API's POST /subjects/{id}/fits) and show its progress."""
    started = time.perf_counter()
    principal = _admit(request, started, "fit", "ask for fits", same_origin=True)
    if isinstance(principal, Response):
        return principal
    form = await request.form()
    model, trial_id = str(form.get("model") or "sum"), _int(form.get("trial_id"))
    try:
        job_id = await run_in_threadpool(data.request_fit, request.app, code, model, trial_id)
    except GaitlabError as error:
        return _error(request, principal, status_of(error), "Fit refused", str(error), started)
    return _headers(RedirectResponse(f"/web/jobs/{job_id}", status_code=303), started)


@router.get("/cohort", response_class=HTMLResponse)
def cohort_page(request: Request) -> Response:
    return cohort_report_page(request)


def cohort_report_page(request: Request, report: dict | None = None, *,
                       principal: Principal | None = None) -> Response:
    """The cohort report page (also GET /cohort/report with Accept: text/html, which passes its
    JSON report; the page recomputes its tables from the same stored fit documents)."""
    started = time.perf_counter()
    principal = _admit(request, started, "read_reports", "read cohort reports", principal=principal, bearer=True)
    if isinstance(principal, Response):
        return principal
    with request.app.state.db.read() as session:
        context = data.cohort_context(session)
    return render(request, "cohort.html", {"principal": principal, **context}, started)


def _normal_sets_page(request: Request, principal: Principal, started: float, error: str | None = None,
                      status: int = 200) -> Response:
    data_dir = request.app.state.settings.data_dir
    sets = [data.normal_set(key, data_dir) for key in [*data.installed_set_keys(), *normal_sets.lab_set_keys(data_dir)]]
    return render(request, "normal_sets.html", {"principal": principal, "sets": [s for s in sets if s],
                                                "can_admin": principal.can("admin"), "error": error}, started, status)


@router.get("/normal-sets", response_class=HTMLResponse)
def normal_sets_page(request: Request) -> Response:
    started = time.perf_counter()
    principal = _admit(request, started)
    if isinstance(principal, Response):
        return principal
    return _normal_sets_page(request, principal, started)


@router.post("/normal-sets", response_class=HTMLResponse)
async def build_normal_set(request: Request) -> Response:
    """Build a lab normal set from healthy subjects' trials (admin only)."""
    started = time.perf_counter()
    principal = _admit(request, started, "admin", "build normal sets", same_origin=True)
    if isinstance(principal, Response):
        return principal
    form = await request.form()
    codes = [c for c in str(form.get("subjects") or "").replace(",", " ").split() if c]
    key, title = str(form.get("key") or "").strip(), str(form.get("title") or "").strip()[:120]
    try:
        with request.app.state.db.read() as session:
            normal = normal_sets.build_lab_set(session, codes, key, title)
        normal_sets.save_lab_set(request.app.state.settings.data_dir, normal)
    except GaitlabError as error:
        return _normal_sets_page(request, principal, started, str(error), status_of(error))
    return _headers(RedirectResponse("/web/normal-sets", status_code=303), started)


@router.get("/jobs/{job_id}.json")
def job_state(request: Request, job_id: int) -> Response:
    principal = web_principal(request)
    if principal is None:
        return JSONResponse({"detail": "signed out"}, status_code=401)
    with request.app.state.db.read() as session:
        job = data.job_view(session, job_id)
    if job is None:
        return JSONResponse({"detail": f"no job {job_id}"}, status_code=404)
    return _headers(JSONResponse(job), time.perf_counter())


@router.get("/jobs/{job_id}", response_class=HTMLResponse)
def job_page(request: Request, job_id: int) -> Response:
    started = time.perf_counter()
    principal = _admit(request, started)
    if isinstance(principal, Response):
        return principal
    with request.app.state.db.read() as session:
        job = data.job_view(session, job_id)
    if job is None:
        return _error(request, principal, 404, "No such job", f"There is no job {job_id}.", started)
    return render(request, "job.html", {"principal": principal, "job": job,
                                        "subject_code": job.get("subject_code")}, started)


@router.get("/static/{name}")
def static_file(name: str) -> Response:
    path = STATIC_DIR / name
    if "/" in name or name.startswith(".") or path.suffix not in STATIC_TYPES or not path.is_file():
        return Response("not found", status_code=404, media_type="text/plain")
    response = Response(path.read_bytes(), media_type=STATIC_TYPES[path.suffix])
    response.headers["Cache-Control"] = "public, max-age=86400"
    response.headers["X-Content-Type-Options"] = "nosniff"
    return response
