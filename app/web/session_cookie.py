"""The pages' session: a signed, HttpOnly, SameSite=Strict cookie holding the API token's id.

A clinician signs in once with their API token (the same secret the API takes as `Bearer`); the
server checks it, then sets a cookie holding only the token's database id and the sign-in time,
signed with itsdangerous (HMAC-SHA1 over a server-side key). The secret itself never goes back to
the browser. Each request re-reads the token row, so revoking the token ends its web sessions too.

    COOKIE_NAME                 the cookie's name
    session_key(data_dir)       the signing key: $GAITLAB_SESSION_SECRET, else <data dir>/session-key
                                (created 0600 on first use, so sessions survive a restart)
    issue(response, key, id)    set the cookie (Max-Age = SESSION_MAX_AGE_S, Path=/, Secure on HTTPS)
    read(request, key)          the token id in a valid, unexpired cookie, else None
    clear(response)             delete the cookie (sign-out)
"""
from __future__ import annotations

import os
import secrets
from pathlib import Path

from itsdangerous import BadSignature, SignatureExpired, URLSafeTimedSerializer

COOKIE_NAME = "gaitlab_session"
SESSION_MAX_AGE_S = 12 * 3600          # a working day; then sign in again
SALT = "gaitlab.web.session.v1"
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


def issue(response, key: str, token_id: int, *, secure: bool = False) -> None:
    """Set the session cookie for `token_id` on a Starlette response."""
    value = _serializer(key).dumps({"token_id": int(token_id)})
    response.set_cookie(COOKIE_NAME, value, max_age=SESSION_MAX_AGE_S, path="/", httponly=True,
                        samesite="strict", secure=secure)


def read(request, key: str) -> int | None:
    """The token id from a valid, unexpired, untampered cookie on `request`, else None."""
    raw = request.cookies.get(COOKIE_NAME)
    if not raw or len(raw) > 512:
        return None
    try:
        data = _serializer(key).loads(raw, max_age=SESSION_MAX_AGE_S)
    except (BadSignature, SignatureExpired):
        return None
    token_id = data.get("token_id") if isinstance(data, dict) else None
    return token_id if isinstance(token_id, int) else None


def clear(response) -> None:
    response.delete_cookie(COOKIE_NAME, path="/", httponly=True, samesite="strict")
