"""RFC 9457 problem details for every error the API answers with.

    GaitlabError → `gaitlab.app.core.errors.status_of` (the one table: NotFound 404, Conflict 409,
    UnsupportedFile 422, TooLarge 413, …; plain GaitlabError 400); HTTPException (the router's own
    404/405) → its status;
    RequestValidationError → 422 with `errors`; anything else → 500 without internals (logged).
"""
from __future__ import annotations

import logging

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from pydantic import BaseModel
from starlette.exceptions import HTTPException as StarletteHTTPException

from gaitlab.app.core.errors import headers_of, status_of
from gaitlab.pipeline.errors import GaitlabError

log = logging.getLogger("gaitlab.api")
PROBLEM_JSON = "application/problem+json"
TYPE_BASE = "urn:gaitlab:problem:"

TITLES = {400: "Bad request", 401: "Not authenticated", 403: "Forbidden", 404: "Not found",
          405: "Method not allowed", 406: "Not acceptable", 409: "Conflict",
          413: "Content too large", 415: "Unsupported media type", 422: "Unprocessable content", 429: "Too many requests",
          500: "Internal server error", 503: "Service unavailable"}
SLUGS = {400: "bad-request", 401: "unauthenticated", 403: "forbidden", 404: "not-found",
         405: "method-not-allowed", 406: "not-acceptable", 409: "conflict", 413: "too-large",
         415: "unsupported-media-type", 422: "invalid", 429: "quota", 500: "internal", 503: "unavailable"}


class Problem(BaseModel):
    type: str
    title: str
    status: int
    detail: str
    errors: list[dict] | None = None


def problem(status: int, detail: str, *, headers: dict | None = None,
            errors: list | None = None) -> JSONResponse:
    body = {"type": TYPE_BASE + SLUGS.get(status, str(status)),
            "title": TITLES.get(status, "Error"), "status": status, "detail": detail}
    if errors is not None:
        body["errors"] = errors
    return JSONResponse(body, status_code=status, headers=headers, media_type=PROBLEM_JSON)


def _clean_errors(errors) -> list[dict]:
    clean = []
    for error in errors:
        clean.append({"loc": [str(part) for part in error.get("loc", ())],
                      "msg": str(error.get("msg", "")), "type": str(error.get("type", ""))})
    return clean


def install(app: FastAPI) -> None:
    @app.exception_handler(GaitlabError)
    async def _gaitlab(request: Request, error: GaitlabError):
        return problem(status_of(error), str(error), headers=headers_of(error))

    @app.exception_handler(StarletteHTTPException)
    async def _http(request: Request, error: StarletteHTTPException):
        detail = error.detail if isinstance(error.detail, str) else TITLES.get(error.status_code, "")
        if error.status_code == 404 and detail == "Not Found":
            detail = f"there is no resource at {request.url.path}; see /docs for the API"
        if error.status_code == 405:
            detail = f"{request.method} is not allowed on {request.url.path}"
        return problem(error.status_code, detail, headers=getattr(error, "headers", None))

    @app.exception_handler(RequestValidationError)
    async def _invalid(request: Request, error: RequestValidationError):
        errors = _clean_errors(error.errors())
        first = errors[0] if errors else {"loc": [], "msg": "invalid request"}
        detail = f"{'.'.join(first['loc'][1:] or first['loc'])}: {first['msg']}"
        return problem(422, f"the request is not valid: {detail}", errors=errors)

    @app.exception_handler(Exception)
    async def _bug(request: Request, error: Exception):
        log.exception("internal error on %s %s", request.method, request.url.path)
        return problem(500, "an internal error occurred; it has been logged. Please report it "
                            "with the time of the request")


PROBLEM_CONTENT = {PROBLEM_JSON: {"schema": {"$ref": "#/components/schemas/Problem"}}}


def responses(*statuses: int) -> dict:
    """OpenAPI `responses` for the problem statuses a route can answer with."""
    return {status: {"description": TITLES[status], "content": PROBLEM_CONTENT}
            for status in statuses}
