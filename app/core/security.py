"""API tokens and roles.

A token is `glt_` + 32 random bytes (URL-safe base64). Only its sha256 is stored (tokens are
high-entropy secrets, so a fast hash is the right tool, as for GitHub's tokens); the secret is shown
once, when created. Roles (contract: admin, uploader, clinician, ci) map to permissions below;
every route but /health names the permission it needs.
"""

from __future__ import annotations

import collections
import hashlib
import logging
import os
import re
import secrets
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta
from pathlib import Path

from sqlalchemy import delete, func, select
from sqlalchemy.orm import Session

from gaitlab.app.db.models import Role, Token, WebSession, utcnow
from gaitlab.pipeline.errors import GaitlabError

TOKEN_PREFIX = "glt_"
# An absolute path on the server (by its first folder: never one of the API's own routes).
_SERVER_PATH = re.compile(
    r"(?<![\w.:/])/(?:home|tmp|var|srv|data|opt|usr|mnt|media|work|root|etc|"
    r"proc|run|nfs|Users|private)/(?:[^\s'\"/]+/)*([^\s'\"/]*)"
)


def scrub_paths(text: str) -> str:
    """`text` with absolute server paths cut to their last part (`/srv/data/uploads/ab/cd/ef…` →
    `ef…`): what the API and the pages show says which file, never the server's layout."""
    return _SERVER_PATH.sub(lambda match: match.group(1) or "…", text)


# permission -> roles holding it
PERMISSIONS: dict[str, frozenset[Role]] = {
    "read": frozenset({Role.admin, Role.uploader, Role.clinician, Role.ci}),
    "read_reports": frozenset({Role.admin, Role.clinician, Role.ci}),
    "upload": frozenset({Role.admin, Role.uploader}),
    "fit": frozenset({Role.admin, Role.uploader, Role.clinician}),
    "regress": frozenset({Role.admin, Role.ci}),
    "admin": frozenset({Role.admin}),
}


@dataclass(frozen=True)
class Principal:
    """Who is calling: the token's id, role and name."""

    token_id: int
    role: Role
    name: str

    def can(self, permission: str) -> bool:
        return self.role in PERMISSIONS[permission]


def hash_token(secret: str) -> str:
    return hashlib.sha256(secret.encode("utf-8")).hexdigest()


def parse_role(role: str) -> Role:
    try:
        return Role(role)
    except ValueError:
        raise GaitlabError(
            f"unknown role {role!r}; choose one of {', '.join(r.value for r in Role)}"
        ) from None


def create_token(
    session: Session, role: str | Role, name: str = "", *, expires_days: float | None = None
) -> tuple[Token, str]:
    """A new token row and its secret (return the secret to the user once; it is not stored).
    `expires_days`: refused after that long (None: until revoked). The row keeps only the
    public prefix `glt_` (no character of the secret)."""
    secret = TOKEN_PREFIX + secrets.token_urlsafe(32)
    expires = None if expires_days is None else utcnow() + timedelta(days=float(expires_days))
    token = Token(
        token_hash=hash_token(secret),
        prefix=TOKEN_PREFIX,
        role=parse_role(str(role.value if isinstance(role, Role) else role)),
        name=name[:128],
        expires_at=expires,
    )
    session.add(token)
    session.flush()
    return token, secret


def principal_from_token(session: Session, secret: str) -> Principal | None:
    """The principal a bearer secret stands for, or None (unknown, revoked or expired)."""
    if not secret.startswith(TOKEN_PREFIX) or len(secret) > 128:
        return None
    token = session.scalar(select(Token).where(Token.token_hash == hash_token(secret)))
    if token is None or not token_usable(token):
        return None
    return Principal(token.id, token.role, token.name)


def token_usable(token: Token, now: datetime | None = None) -> bool:
    """Neither revoked nor past its expiry."""
    if token.revoked_at is not None:
        return False
    if token.expires_at is None:
        return True
    expires = token.expires_at if token.expires_at.tzinfo else token.expires_at.replace(tzinfo=UTC)
    return expires > (now or utcnow())


def revoke_token(session: Session, token_id: int) -> bool:
    token = session.get(Token, token_id)
    if token is None or token.revoked_at is not None:
        return False
    token.revoked_at = utcnow()
    session.execute(delete(WebSession).where(WebSession.token_id == token_id))  # its pages' sessions end
    return True


def ensure_admin_token(session: Session, path: Path) -> str | None:
    """On first start (no token at all) create an admin token and write it to `path` (0600).
    Returns the path written as a string, or None when tokens exist already."""
    if session.scalar(select(func.count()).select_from(Token)):
        return None
    _, secret = create_token(session, Role.admin, "first-start admin")
    path.parent.mkdir(parents=True, exist_ok=True)
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w") as out:
        out.write(secret + "\n")
    os.chmod(path, 0o600)
    return str(path)


_audit_log = logging.getLogger("gaitlab.audit")


class FailedAuthLimiter:
    """Failed sign-ins and wrong tokens per client address: at most `limit` in `window_s`; past
    that the address is refused (429) until the window has passed. Each failure logs one audit
    line (`action=auth.failed`), with the address and never the secret. Per API process."""

    def __init__(self, limit: int = 10, window_s: float = 60.0, clock: Callable[[], float] = time.monotonic):
        self.limit, self.window_s, self.clock = limit, window_s, clock
        self._failures: dict[str, collections.deque[float]] = {}
        self._lock = threading.Lock()

    def _recent(self, client: str, now: float) -> collections.deque[float]:
        failures = self._failures.setdefault(client, collections.deque())
        while failures and now - failures[0] > self.window_s:
            failures.popleft()
        return failures

    def blocked(self, client: str) -> bool:
        with self._lock:
            return len(self._recent(client, self.clock())) >= self.limit

    def failed(self, client: str, where: str) -> None:
        with self._lock:
            now = self.clock()
            failures = self._recent(client, now)
            failures.append(now)
            count = len(failures)
            if len(self._failures) > 10_000:  # bounded memory under a spray of addresses
                self._failures = {client: failures}
        _audit_log.warning(
            "token=- role=- action=auth.failed client=%s where=%s failures_in_window=%d", client, where, count
        )


def audit(principal: Principal, action: str, **details: object) -> None:
    """One line per change made through the API: who (token id and role), what, on which ids.
    Subjects appear by their lab code only; no file contents or names of people."""
    fields = " ".join(f"{key}={value}" for key, value in sorted(details.items()))
    _audit_log.info("token=%s role=%s action=%s %s", principal.token_id, principal.role.value, action, fields)
