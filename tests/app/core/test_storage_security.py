"""Content-addressed storage (atomic, once per content, nothing left on failure), settings, and
tokens (hashed, roles, revocation, the first-start admin token file)."""

from __future__ import annotations

import hashlib
import io
import os
import stat

import pytest

from gaitlab.app.core.config import load_settings
from gaitlab.app.core.errors import TooLarge
from gaitlab.app.core.security import (
    PERMISSIONS,
    create_token,
    ensure_admin_token,
    hash_token,
    principal_from_token,
    revoke_token,
)
from gaitlab.app.core.storage import Storage
from gaitlab.app.db.models import Role, Token
from gaitlab.pipeline.errors import GaitlabError


def test_storage_is_content_addressed_and_atomic(tmp_path):
    store = Storage(tmp_path / "u")
    data = os.urandom(3 << 20)
    first = store.put_stream(io.BytesIO(data), max_bytes=10 << 20)
    again = store.put_stream(io.BytesIO(data), max_bytes=10 << 20)
    assert first.sha256 == hashlib.sha256(data).hexdigest() == again.sha256
    assert first.path == again.path and first.path.read_bytes() == data
    assert stat.S_IMODE(first.path.stat().st_mode) == 0o400
    assert [p.name for p in (tmp_path / "u").rglob("*") if p.is_file()] == [first.sha256]


def test_storage_keeps_nothing_when_too_large_or_check_fails(tmp_path):
    store = Storage(tmp_path / "u")
    with pytest.raises(TooLarge):
        store.put_stream(io.BytesIO(b"x" * 5000), max_bytes=4000)

    def refuse(path, size):
        assert path.read_bytes() == b"y" * 100 and size == 100  # checked before it is placed
        raise GaitlabError("no")

    with pytest.raises(GaitlabError):
        store.put_stream(io.BytesIO(b"y" * 100), max_bytes=4000, check=refuse)
    assert [p for p in (tmp_path / "u").rglob("*") if p.is_file()] == []
    with pytest.raises(GaitlabError):
        store.path_for("../../etc/passwd")


def test_settings_from_environment(tmp_path):
    s = load_settings({"GAITLAB_DATA_DIR": str(tmp_path), "GAITLAB_MAX_UPLOAD_MB": "5"}, dotenv=None)
    assert s.max_upload_bytes == 5 * 1024 * 1024
    assert s.url == f"sqlite:///{(tmp_path / 'gaitlab.sqlite3').resolve()}"
    with pytest.raises(GaitlabError, match="GAITLAB_MAX_UPLOAD_MB"):
        load_settings({"GAITLAB_MAX_UPLOAD_MB": "lots"}, dotenv=None)
    with pytest.raises(GaitlabError, match="heartbeat"):
        load_settings({"GAITLAB_HEARTBEAT_S": "100"}, dotenv=None)
    with pytest.raises(GaitlabError, match="DATABASE_URL"):
        load_settings({"DATABASE_URL": "mysql://x"}, dotenv=None)
    assert load_settings({"GAITLAB_TOKEN_CACHE_S": "0"}, dotenv=None).token_cache_s == 0
    with pytest.raises(GaitlabError, match="token_cache_s"):  # revocation must stay prompt
        load_settings({"GAITLAB_TOKEN_CACHE_S": "3600"}, dotenv=None)
    env_file = tmp_path / ".env"
    env_file.write_text("# comment\nGAITLAB_MAX_UPLOAD_MB=7\n")
    assert load_settings({}, dotenv=env_file).max_upload_mb == 7


def test_tokens_are_hashed_and_revocable(db):
    with db.write() as session:
        token, secret = create_token(session, "clinician", "dr x")
    with db.read() as session:
        stored = session.get(Token, token.id)
        assert stored.token_hash == hash_token(secret) and secret not in stored.token_hash
        principal = principal_from_token(session, secret)
    assert principal.role is Role.clinician and principal.can("read_reports")
    assert not principal.can("upload")
    with db.write() as session:
        assert revoke_token(session, token.id)
    with db.read() as session:
        assert principal_from_token(session, secret) is None
        assert principal_from_token(session, "glt_" + "x" * 43) is None
    with pytest.raises(GaitlabError, match="unknown role"), db.write() as session:
        create_token(session, "superuser")
    assert set(PERMISSIONS["read"]) == set(Role)


def test_first_start_admin_token_file(db, tmp_path):
    path = tmp_path / "data" / "admin-token"
    with db.write() as session:
        assert ensure_admin_token(session, path) == str(path)
    assert stat.S_IMODE(path.stat().st_mode) == 0o600
    with db.read() as session:
        assert principal_from_token(session, path.read_text().strip()).role is Role.admin
    with db.write() as session:
        assert ensure_admin_token(session, path) is None  # only on an empty database
