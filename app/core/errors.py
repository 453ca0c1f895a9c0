"""The service's errors: one class per kind of problem a user can fix, each with its HTTP status.

    ServiceError            a GaitlabError with `status` (400) and optional response `headers`
      BadRequest            400  the request asks for something impossible (a bad choice, no file)
      NotAuthenticated      401  no token / unknown token (carries WWW-Authenticate)
      Forbidden             403  the role may not do this
      NotFound              404  no such subject, trial, fit, job, visit, regression …
      Conflict              409  the request contradicts what is stored (duplicate id, not ready yet)
      TooLarge              413  an upload past the size limit
      UnsupportedMediaType  415  the body is not in a media type the route reads
      Unprocessable         422  the body is well-formed but its content cannot be used
      TooManyRequests       429  past a quota (the caller's live jobs of a kind)
      Unavailable           503  a service the request needs (the database) does not answer
    status_of(error)        the HTTP status of any GaitlabError: a ServiceError's own; the
                            pipeline's UnsupportedFile 422 (not a trial file, or damaged); any
                            other GaitlabError 400

The API's problem JSON (`gaitlab.app.api.problems`) and the pages' error page
(`gaitlab.app.web.pages`) both answer with `status_of(error)`; services raise these (or a
subclass naming their case, e.g. `jobs.queue.QuotaExceeded(TooManyRequests)`) and never choose
a status themselves. Anything that is not a GaitlabError is a bug: 500, logged.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

from gaitlab.pipeline.errors import GaitlabError, UnsupportedFile


class ServiceError(GaitlabError):
    """A problem the user can fix, answered with `status` (and `headers`, e.g. WWW-Authenticate)."""

    status: ClassVar[int] = 400

    def __init__(self, message: object = "", *, headers: Mapping[str, str] | None = None):
        super().__init__(message)
        self.headers = dict(headers) if headers else None


class BadRequest(ServiceError):
    status = 400


class NotAuthenticated(ServiceError):
    status = 401


class Forbidden(ServiceError):
    status = 403


class NotFound(ServiceError):
    status = 404


class Conflict(ServiceError):
    status = 409


class TooLarge(ServiceError):
    status = 413


class UnsupportedMediaType(ServiceError):
    status = 415


class Unprocessable(ServiceError):
    status = 422


class TooManyRequests(ServiceError):
    status = 429


class Unavailable(ServiceError):
    status = 503


# The pipeline's own error types (it imports nothing from the service) and their status.
PIPELINE_STATUS: dict[type[GaitlabError], int] = {UnsupportedFile: 422}


def status_of(error: GaitlabError) -> int:
    """The HTTP status that answers `error` (module docstring)."""
    if isinstance(error, ServiceError):
        return error.status
    for kind, status in PIPELINE_STATUS.items():
        if isinstance(error, kind):
            return status
    return 400


def headers_of(error: GaitlabError) -> dict[str, str] | None:
    """The response headers `error` asks for (None: none)."""
    return error.headers if isinstance(error, ServiceError) else None


def raise_for_problem(response: Any, what: str = "") -> None:
    """A client's view of an error answer (status ≥ 400) from a gaitlab service: a `GaitlabError` with
    the problem's `detail` (`what: ` before it when given); nothing for a success. For the CLI's and
    the study's `--url` paths."""
    if response.status_code < 400:
        return
    try:
        detail = response.json().get("detail", response.text)
    except ValueError:
        detail = response.text[:200]
    prefix = f"{what}: " if what else ""
    raise GaitlabError(f"{prefix}the service answered {response.status_code}: {detail}")
