"""Sign-in and roles for the pages as FastAPI dependencies, and the one place every page response
gets its headers (issue 12.5: no per-route `_admit` + isinstance checks, no hand-made timers).

    PageRoute                   the pages' route class: times the request, adds the security and
                                `Server-Timing` headers to every answer, and turns a `Refusal`
                                raised by a dependency into its page (303 to sign-in, or 403)
    WebUser                     Annotated dependency: the signed-in principal (cookie)
    ReportReader                ... who may read reports (a Bearer token also signs in: the API's
                                report routes hand their HTML over to the pages)
    Uploader, Fitter, Admin     ... with `upload`, `fit`, `admin`
    SameSite* variants          the same for POSTs, which must also come from our own pages
    render(request, name, context, status)   a template with the base context

Roles and permissions are the API's (`gaitlab.app.core.security.PERMISSIONS`).
"""

from __future__ import annotations

import hashlib
import time
from collections.abc import Callable, Coroutine
from datetime import UTC, datetime
from pathlib import Path
from typing import Annotated, Any
from urllib.parse import quote, urlsplit

from fastapi import Depends, Request
from fastapi.responses import HTMLResponse, RedirectResponse, Response
from fastapi.routing import APIRoute
from fastapi.templating import Jinja2Templates

from gaitlab.app.core.security import Principal
from gaitlab.app.core.version import code_version
from gaitlab.app.web import data, session_cookie

HERE = Path(__file__).resolve().parent
CSP = (
    "default-src 'self'; img-src 'self' data:; style-src 'self'; script-src 'self'; "
    "connect-src 'self'; font-src 'self'; object-src 'none'; base-uri 'none'; "
    "form-action 'self'; frame-ancestors 'none'"
)
templates = Jinja2Templates(directory=str(HERE / "templates"))


class Refusal(Exception):
    """A page request turned away: `response(request)` is what the browser gets."""

    def __init__(self, status: int, title: str = "", detail: str = "", principal: Principal | None = None):
        super().__init__(detail)
        self.status, self.title, self.detail, self.principal = status, title, detail, principal

    def response(self, request: Request) -> Response:
        if self.status == 303:
            target = request.url.path + (f"?{request.url.query}" if request.url.query else "")
            return RedirectResponse(f"/web/sign-in?next={quote(target)}", status_code=303)
        return render(
            request,
            "error.html",
            {"principal": self.principal, "title": self.title, "detail": self.detail},
            self.status,
        )


def refuse(status: int, title: str, detail: str, principal: Principal | None) -> Refusal:
    return Refusal(status, title, detail, principal)


def page_headers(response: Response, started: float) -> Response:
    """The security headers, no caching of patient data (unless the route set its own
    Cache-Control, e.g. static files), and the server's time since `started` in `Server-Timing`."""
    headers = response.headers
    headers.setdefault("Cache-Control", "no-store")
    headers["Content-Security-Policy"] = CSP
    headers["X-Content-Type-Options"] = "nosniff"
    headers["Referrer-Policy"] = "same-origin"
    headers["X-Frame-Options"] = "DENY"
    headers["Server-Timing"] = f"app;dur={(time.perf_counter() - started) * 1000:.1f}"
    return response


class PageRoute(APIRoute):
    """Every page answer gets `page_headers`; a `Refusal` from a dependency becomes its page."""

    def get_route_handler(self) -> Callable[[Request], Coroutine[Any, Any, Response]]:
        handler = super().get_route_handler()

        async def timed(request: Request) -> Response:
            started = time.perf_counter()
            try:
                response = await handler(request)
            except Refusal as refusal:
                response = refusal.response(request)
            return page_headers(response, started)

        return timed


def session_key(request: Request) -> str:
    state = request.app.state
    if not getattr(state, "web_session_key", None):
        state.web_session_key = session_cookie.session_key(state.settings.data_dir)
    return state.web_session_key


def web_principal(request: Request) -> Principal | None:
    """The signed-in principal from the session cookie (None when absent, bad, expired or revoked)."""
    token_id = session_cookie.read(request, session_key(request))
    if token_id is None:
        return None
    with request.app.state.db.read() as session:
        return data.principal_for_token_id(session, token_id)


def _bearer_principal(request: Request) -> Principal | None:
    scheme, _, secret = request.headers.get("authorization", "").partition(" ")
    if scheme.lower() != "bearer" or not secret.strip():
        return None
    with request.app.state.db.read() as session:
        return data.principal_for_secret(session, secret.strip())


def same_origin(request: Request) -> bool:
    """POSTs must come from our own pages (SameSite=Strict already keeps the cookie off others'):
    the browser's Sec-Fetch-Site, else the Origin header, must name this server."""
    site = request.headers.get("sec-fetch-site")
    if site is not None:
        return site in ("same-origin", "none")
    origin = request.headers.get("origin")
    if not origin or origin == "null":
        return origin is None  # a non-browser client (curl, tests) sends no Origin
    return urlsplit(origin).netloc == request.url.netloc


def signed_in(request: Request) -> Principal:
    principal = web_principal(request)
    if principal is None:
        raise Refusal(303)
    return principal


def _reader(request: Request) -> Principal:
    principal = (
        getattr(request.state, "api_principal", None) or web_principal(request) or _bearer_principal(request)
    )
    if principal is None:
        raise Refusal(303)
    return _check(principal, "read_reports", "read reports")


def _check(principal: Principal, permission: str, what: str) -> Principal:
    if not principal.can(permission):
        raise refuse(
            403,
            "Not allowed",
            f"The {principal.role.value} role may not {what}. Ask your "
            "lab's administrator for a token with a role that may.",
            principal,
        )
    return principal


def may(permission: str, what: str, *, post: bool = False) -> Callable[[Request], Principal]:
    """A dependency: the signed-in principal holding `permission` (else 403 saying it may not
    `what`); with `post`, the request must also come from this server's own pages."""

    def check(request: Request) -> Principal:
        principal = _check(signed_in(request), permission, what)
        if post and not same_origin(request):
            raise refuse(403, "Not allowed", f"Please {what} from this server's own page.", principal)
        return principal

    return check


WebUser = Annotated[Principal, Depends(signed_in)]
ReportReader = Annotated[Principal, Depends(_reader)]
Uploader = Annotated[Principal, Depends(may("upload", "upload trials or change records"))]
PostingUploader = Annotated[Principal, Depends(may("upload", "upload trials or change records", post=True))]
PostingFitter = Annotated[Principal, Depends(may("fit", "ask for fits", post=True))]
Admin = Annotated[Principal, Depends(may("admin", "delete records or build normal sets"))]
PostingAdmin = Annotated[Principal, Depends(may("admin", "delete records or build normal sets", post=True))]


def _version() -> str:
    return code_version()


def _static_url(name: str) -> str:
    path = HERE / "static" / name
    digest = hashlib.sha256(path.read_bytes()).hexdigest()[:10] if path.exists() else "0"
    return f"/web/static/{name}?v={digest}"


templates.env.globals["static_url"] = _static_url


def render(request: Request, name: str, context: dict[str, Any], status: int = 200) -> HTMLResponse:
    principal = context.get("principal")
    base = {
        "version": _version(),
        "now": datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC"),
        "can_read_reports": bool(principal and principal.can("read_reports")),
        "can_upload": bool(principal and principal.can("upload")),
        "can_admin": bool(principal and principal.can("admin")),
    }
    return templates.TemplateResponse(request, name, {**base, **context}, status_code=status)
