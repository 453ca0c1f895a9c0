"""`Annotated` dependencies the routes (and the web pages in `gaitlab.app.web`) share.

SettingsDep         the app's Settings
DatabaseDep         the app's `Database` (engine + read/write sessions)
ReadSession         a read-only SQLAlchemy session for the request
WriteSession        a session whose transaction commits when the route returns
PrincipalDep        the caller from `Authorization: Bearer <token>` (401 when absent/wrong;
                    a valid token is re-checked at most every Settings.token_cache_s)
require(permission) a dependency: the principal, or 403 when its role lacks `permission`
                    (permissions and roles: gaitlab.app.core.security.PERMISSIONS)
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from typing import Annotated, Any

from fastapi import Depends, Request
from fastapi.concurrency import run_in_threadpool
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer
from sqlalchemy import update
from sqlalchemy.orm import Session

from gaitlab.app.core.cache import LruCache
from gaitlab.app.core.config import Settings
from gaitlab.app.core.errors import Forbidden, NotAuthenticated, TooManyRequests
from gaitlab.app.core.security import (
    PERMISSIONS,
    FailedAuthLimiter,
    Principal,
    hash_token,
    principal_from_token,
)
from gaitlab.app.db.engine import Database
from gaitlab.app.db.models import Token, utcnow

bearer = HTTPBearer(auto_error=False, description="an API token from `gaitlab token create`")
LAST_USED_EVERY_S = 300.0
_last_used_written: dict[int, float] = {}


# Trivial dependencies are `async def` so that FastAPI does not send each through the threadpool
# (a thread hop per dependency per request is what dominates latency under load).
async def get_settings(request: Request) -> Settings:
    return request.app.state.settings


async def get_database(request: Request) -> Database:
    return request.app.state.db


SettingsDep = Annotated[Settings, Depends(get_settings)]
DatabaseDep = Annotated[Database, Depends(get_database)]


def read_session(db: DatabaseDep) -> Iterator[Session]:
    with db.read() as session:
        yield session


def write_session(db: DatabaseDep) -> Iterator[Session]:
    with db.write() as session:
        yield session


ReadSession = Annotated[Session, Depends(read_session)]
# scope="function": the transaction commits when the route returns, BEFORE the response is sent
# (FastAPI ≥ 0.118 otherwise runs a yield dependency's exit after sending it): a client that is
# told 201/202 can read what it created at once, and a failed commit is a 500, never a 2xx.
WriteSession = Annotated[Session, Depends(write_session, scope="function")]
UNAUTHENTICATED = {"WWW-Authenticate": "Bearer"}


async def current_principal(
    request: Request,
    db: DatabaseDep,
    credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(bearer)],
) -> Principal:
    """The caller. A token found valid is trusted for `Settings.token_cache_s` (default 5 s) by
    this process without asking the database again, so a revoked token is refused within that
    time; unknown or revoked tokens are never cached."""
    if credentials is None:
        raise NotAuthenticated(
            "this route needs a token: send 'Authorization: Bearer <token>' "
            "(an admin creates one with `gaitlab token create --role ROLE`)",
            headers=UNAUTHENTICATED,
        )
    cache: LruCache[Principal] = request.app.state.principals
    key = hash_token(credentials.credentials)
    principal = cache.get(key)
    if principal is None:
        limiter = failed_auth_limiter(request)
        client = request.client.host if request.client else "-"
        if limiter.blocked(client):
            raise TooManyRequests(
                "too many wrong tokens from this address; wait a minute",
                headers={"Retry-After": str(int(limiter.window_s))},
            )
        try:
            principal = await run_in_threadpool(_check_token, db, credentials.credentials)
        except NotAuthenticated:
            limiter.failed(client, request.url.path)
            raise
        cache.put(key, principal)
    return principal


def failed_auth_limiter(request: Request) -> FailedAuthLimiter:
    """The app's limiter of failed authentications (one per API process; the pages share it)."""
    state = request.app.state
    if getattr(state, "failed_auth", None) is None:
        state.failed_auth = FailedAuthLimiter()
    return state.failed_auth


def _check_token(db: Database, secret: str) -> Principal:
    with db.read() as session:
        principal = principal_from_token(session, secret)
    if principal is None:
        raise NotAuthenticated(
            "the token is unknown, revoked or expired; ask an admin for a new one", headers=UNAUTHENTICATED
        )
    _touch(db, principal.token_id)
    return principal


def _touch(db: Database, token_id: int) -> None:
    """Record when a token was last used, at most every LAST_USED_EVERY_S per token and process."""
    now = time.monotonic()
    if now - _last_used_written.get(token_id, -LAST_USED_EVERY_S) < LAST_USED_EVERY_S:
        return
    _last_used_written[token_id] = now
    with db.write() as session:
        session.execute(update(Token).where(Token.id == token_id).values(last_used_at=utcnow()))


PrincipalDep = Annotated[Principal, Depends(current_principal)]


def require(permission: str) -> Any:  # a FastAPI dependency (Depends is typed Any, to stand as a default)
    """A dependency giving the principal when its role holds `permission`, else 403."""
    roles = PERMISSIONS[permission]

    async def check(principal: PrincipalDep) -> Principal:
        if principal.role not in roles:
            allowed = ", ".join(sorted(r.value for r in roles))
            raise Forbidden(f"the {principal.role.value} role may not do this; it needs one of: {allowed}")
        return principal

    return Depends(check)
