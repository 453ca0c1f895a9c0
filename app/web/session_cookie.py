"""The pages' session: a server-side record (table `web_sessions`) named by a random id, carried
in a signed, HttpOnly, SameSite=Strict cookie.

A clinician signs in once with their API token (the same secret the API takes as `Bearer`); the
server checks it, creates a session row (a 256-bit random id, the token's id, the times) and sets
a cookie holding only that id, signed with itsdangerous (HMAC over a server-side key). The secret
never goes back to the browser. Every request looks the row up: sign-out deletes it, revoking or
expiring the token deletes or refuses it, so a replayed cookie is dead at once. A session ends
after IDLE_TIMEOUT_S without a request and SESSION_MAX_AGE_S after sign-in, whichever is first.
The cookie is `Secure` when the request came over HTTPS (behind a TLS proxy: `serve
--proxy-headers`, so that X-Forwarded-Proto is believed). Rows of sessions that ended without a
sign-out (idle, past the absolute limit) are deleted at every sign-in (`purge_expired`), so the
table holds about one row per live session.

    COOKIE_NAME                     the cookie's name
    session_key(data_dir)           the signing key: $GAITLAB_SESSION_SECRET, else <data dir>/session-key
                                    (created 0600 on first use, so sessions survive a restart)
    issue(request, response, id)    create the session for token `id` and set its cookie
    read(request, key)              the token id of a live session, else None (renews idle time)
    end(request, response)          sign-out: delete the session row and the cookie
    purge_expired(session, now)     delete every session row past its idle or absolute limit
"""

from __future__ import annotations

import os
import secrets
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Any, cast

from itsdangerous import BadSignature, SignatureExpired, URLSafeTimedSerializer
from sqlalchemy import CursorResult, delete, update
from sqlalchemy.orm import Session
from starlette.requests import Request
from starlette.responses import Response

from gaitlab.app.db.models import Token, WebSession, utcnow

COOKIE_NAME = "gaitlab_session"
SESSION_MAX_AGE_S = 12 * 3600  # a working day; then sign in again
IDLE_TIMEOUT_S = float(os.environ.get("GAITLAB_SESSION_IDLE_S", "1800"))
TOUCH_EVERY_S = 60.0  # last_seen_at is written at most this often per session
SALT = "gaitlab.web.session.v2"
KEY_FILE = "session-key"


def session_key(data_dir: Path) -> str:
    """The signing key: GAITLAB_SESSION_SECRET if set, else a random key kept in the data dir."""
    configured = os.environ.get("GAITLAB_SESSION_SECRET", "")
    if configured:
        return configured
    path = Path(data_dir) / KEY_FILE
    try:
        return path.read_text(encoding="utf-8").strip()
    except FileNotFoundError:
        pass
    path.parent.mkdir(parents=True, exist_ok=True)
    key = secrets.token_urlsafe(48)
    try:
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    except FileExistsError:  # another process won the race: use its key
        return path.read_text(encoding="utf-8").strip()
    with os.fdopen(fd, "w", encoding="utf-8") as out:
        out.write(key + "\n")
    return key


def _serializer(key: str) -> URLSafeTimedSerializer:
    return URLSafeTimedSerializer(key, salt=SALT)


def _key(request: Request) -> str:
    state = request.app.state
    if getattr(state, "web_session_key", None) is None:
        state.web_session_key = session_key(state.settings.data_dir)
    return state.web_session_key


def issue(request: Request, response: Response, token_id: int) -> None:
    """Create a session for `token_id` and set its cookie on the Starlette `response`."""
    sid = secrets.token_urlsafe(32)
    with request.app.state.db.write() as session:
        purge_expired(session, utcnow())
        session.add(WebSession(id=sid, token_id=int(token_id)))
    response.set_cookie(
        COOKIE_NAME,
        _serializer(_key(request)).dumps({"sid": sid}),
        max_age=SESSION_MAX_AGE_S,
        path="/",
        httponly=True,
        samesite="strict",
        secure=request.url.scheme == "https",
    )


def _sid(request: Request, key: str) -> str | None:
    raw = request.cookies.get(COOKIE_NAME)
    if not raw or len(raw) > 512:
        return None
    try:
        data = _serializer(key).loads(raw, max_age=SESSION_MAX_AGE_S)
    except (BadSignature, SignatureExpired):
        return None
    sid = data.get("sid") if isinstance(data, dict) else None
    return sid if isinstance(sid, str) and len(sid) <= 64 else None


def _aware(moment: datetime) -> datetime:
    return moment.replace(tzinfo=UTC) if moment.tzinfo is None else moment


def read(request: Request, key: str) -> int | None:
    """The token id of the cookie's live session, else None. A session past its idle or absolute
    limit, or whose token is revoked or expired, is deleted."""
    sid = _sid(request, key)
    if sid is None:
        return None
    now = utcnow()
    db = request.app.state.db
    with db.read() as session:
        row = session.get(WebSession, sid)
        if row is None:
            return None
        token = session.get(Token, row.token_id)
        live = (
            token is not None
            and token.revoked_at is None
            and (token.expires_at is None or _aware(token.expires_at) > now)
            and now - _aware(row.created_at) <= timedelta(seconds=SESSION_MAX_AGE_S)
            and now - _aware(row.last_seen_at) <= timedelta(seconds=IDLE_TIMEOUT_S)
        )
        touch = live and now - _aware(row.last_seen_at) > timedelta(seconds=TOUCH_EVERY_S)
        token_id = row.token_id
    if not live or touch:  # a write only to end the session or renew its idle time
        with db.write() as session:
            if live:
                session.execute(update(WebSession).where(WebSession.id == sid).values(last_seen_at=now))
            else:
                session.execute(delete(WebSession).where(WebSession.id == sid))
    return token_id if live else None


def end(request: Request, response: Response) -> None:
    """Sign-out: the session row goes (a replayed cookie is refused) and the cookie is cleared."""
    sid = _sid(request, _key(request))
    if sid is not None:
        with request.app.state.db.write() as session:
            session.execute(delete(WebSession).where(WebSession.id == sid))
    response.delete_cookie(
        COOKIE_NAME, path="/", httponly=True, samesite="strict", secure=request.url.scheme == "https"
    )


def purge_expired(session: Session, now: datetime) -> int:
    """Delete the rows of sessions past their idle or absolute limit (ended without a sign-out:
    `read` deletes only the row of a cookie it is shown) in the caller's transaction."""
    result = session.execute(
        delete(WebSession).where(
            (WebSession.created_at < now - timedelta(seconds=SESSION_MAX_AGE_S))
            | (WebSession.last_seen_at < now - timedelta(seconds=IDLE_TIMEOUT_S))
        )
    )
    return cast(CursorResult[Any], result).rowcount or 0  # a DELETE's result is a CursorResult


def end_all_for_token(session: Session, token_id: int) -> int:
    """Every session of a token (revocation): deleted in the caller's transaction."""
    result = session.execute(delete(WebSession).where(WebSession.token_id == token_id))
    return cast(CursorResult[Any], result).rowcount or 0  # a DELETE's result is a CursorResult
