"""RFC 9457 problem details for every error the API answers with.

GaitlabError → `gaitlab.app.core.errors.status_of` (the one table: NotFound 404, Conflict 409,
UnsupportedFile 422, TooLarge 413, …; plain GaitlabError 400); HTTPException (the router's own
404/405) → its status;
RequestValidationError → 422 with `errors`; the database unreachable → 503, the disk full
→ 507 (both with Retry-After); anything else → 500 without internals (logged). 405 lists every
method the path allows in `Allow`. Absolute server paths never appear in a detail
(gaitlab.app.core.security.scrub_paths).
"""

from __future__ import annotations

import errno
import logging
from collections.abc import Mapping, Sequence
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from fastapi.routing import iter_route_contexts
from pydantic import BaseModel
from sqlalchemy.exc import InterfaceError, OperationalError
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.routing import Match

from gaitlab.app.core.errors import headers_of, status_of
from gaitlab.app.core.security import scrub_paths
from gaitlab.pipeline.errors import GaitlabError

log = logging.getLogger("gaitlab.api")
PROBLEM_JSON = "application/problem+json"
TYPE_BASE = "urn:gaitlab:problem:"

TITLES = {
    400: "Bad request",
    401: "Not authenticated",
    403: "Forbidden",
    404: "Not found",
    405: "Method not allowed",
    406: "Not acceptable",
    408: "Request timeout",
    409: "Conflict",
    413: "Content too large",
    415: "Unsupported media type",
    422: "Unprocessable content",
    429: "Too many requests",
    500: "Internal server error",
    503: "Service unavailable",
    507: "Insufficient storage",
}
SLUGS = {
    400: "bad-request",
    401: "unauthenticated",
    403: "forbidden",
    404: "not-found",
    405: "method-not-allowed",
    406: "not-acceptable",
    408: "timeout",
    409: "conflict",
    413: "too-large",
    415: "unsupported-media-type",
    422: "invalid",
    429: "quota",
    500: "internal",
    503: "unavailable",
    507: "insufficient-storage",
}
DISK_FULL_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT})


class Problem(BaseModel):
    type: str
    title: str
    status: int
    detail: str
    errors: list[dict[str, Any]] | None = None


def problem(
    status: int,
    detail: str,
    *,
    headers: Mapping[str, str] | None = None,
    errors: list[dict[str, Any]] | None = None,
) -> JSONResponse:
    body: dict[str, Any] = {
        "type": TYPE_BASE + SLUGS.get(status, str(status)),
        "title": TITLES.get(status, "Error"),
        "status": status,
        "detail": detail,
    }
    if errors is not None:
        body["errors"] = errors
    return JSONResponse(body, status_code=status, headers=headers, media_type=PROBLEM_JSON)


def _clean_errors(errors: Sequence[Any]) -> list[dict[str, Any]]:
    clean = []
    for error in errors:
        clean.append(
            {
                "loc": [str(part) for part in error.get("loc", ())],
                "msg": str(error.get("msg", "")),
                "type": str(error.get("type", "")),
            }
        )
    return clean


def install(app: FastAPI) -> None:
    @app.exception_handler(GaitlabError)
    async def _gaitlab(request: Request, error: GaitlabError) -> JSONResponse:
        return problem(status_of(error), scrub_paths(str(error)), headers=headers_of(error))

    @app.exception_handler(OperationalError)
    @app.exception_handler(InterfaceError)
    async def _database_down(request: Request, error: Exception) -> JSONResponse:
        log.error(
            "database error on %s %s: %s", request.method, request.url.path, str(error).splitlines()[0][:300]
        )
        return problem(
            503,
            "the database is not reachable; try again in a minute (the on-call engineer sees it on /health)",
            headers={"Retry-After": "30"},
        )

    @app.exception_handler(OSError)
    async def _os_error(request: Request, error: OSError) -> JSONResponse:
        if error.errno not in DISK_FULL_ERRNOS:
            return await _bug(request, error)
        log.error("disk full on %s %s", request.method, request.url.path)
        return problem(
            507,
            "the server's disk is full; nothing was stored. Try again later "
            "(the on-call engineer sees it on /health)",
            headers={"Retry-After": "60"},
        )

    @app.exception_handler(StarletteHTTPException)
    async def _http(request: Request, error: StarletteHTTPException) -> JSONResponse:
        detail = error.detail if isinstance(error.detail, str) else TITLES.get(error.status_code, "")
        if error.status_code == 404 and detail == "Not Found":
            detail = f"there is no resource at {request.url.path}; see /docs for the API"
        headers = getattr(error, "headers", None)
        if error.status_code == 405:
            allowed = _allowed_methods(request)
            detail = f"{request.method} is not allowed on {request.url.path}; allowed: {allowed}"
            headers = {**(headers or {}), "Allow": allowed}
        return problem(error.status_code, detail, headers=headers)

    @app.exception_handler(RequestValidationError)
    async def _invalid(request: Request, error: RequestValidationError) -> JSONResponse:
        errors = _clean_errors(error.errors())
        first = errors[0] if errors else {"loc": [], "msg": "invalid request"}
        detail = f"{'.'.join(first['loc'][1:] or first['loc'])}: {first['msg']}"
        return problem(422, f"the request is not valid: {detail}", errors=errors)

    @app.exception_handler(Exception)
    async def _bug(request: Request, error: Exception) -> JSONResponse:
        log.exception("internal error on %s %s", request.method, request.url.path)
        return problem(
            500,
            "an internal error occurred; it has been logged. Please report it with the time of the request",
        )


def _allowed_methods(request: Request) -> str:
    """Every method some route serves on this path (Starlette names only the first route's).
    The routes of included routers are walked too (`iter_route_contexts`: FastAPI ≥ 0.160 keeps
    an included router as one entry of `app.router.routes`, without methods of its own)."""
    methods: set[str] = set()
    for route in iter_route_contexts(request.app.router.routes):
        match, _ = route.matches({**request.scope, "method": "\x00"})
        if match is not Match.NONE:
            methods |= set(getattr(route, "methods", None) or ())
    if "GET" in methods:
        methods.add("HEAD")
    return ", ".join(sorted(methods))


PROBLEM_CONTENT = {PROBLEM_JSON: {"schema": {"$ref": "#/components/schemas/Problem"}}}


# A route's OpenAPI `responses` (status → description, content …), the type FastAPI's decorators take.
Responses = dict[int | str, dict[str, Any]]


def responses(*statuses: int) -> Responses:
    """OpenAPI `responses` for the problem statuses a route can answer with."""
    return {status: {"description": TITLES[status], "content": PROBLEM_CONTENT} for status in statuses}
