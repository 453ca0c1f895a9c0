"""Fixtures for the service tests: a real database per test on each engine (a SQLite file in a
tmp dir; a fresh PostgreSQL database created and dropped around the test), settings with short
leases, and an API client with tokens for each role. Plain helpers: svc_helpers.py."""

from __future__ import annotations

import pytest

from gaitlab.app.core.config import Settings
from gaitlab.app.core.security import create_token
from gaitlab.app.db.models import Role
from gaitlab.app.db.setup import open_database

from svc_helpers import create_pg_database, drop_pg_database, fast_settings, postgres_reachable


@pytest.fixture(params=["sqlite", pytest.param("postgres", marks=pytest.mark.postgres)])
def database_url(request, tmp_path):
    """A real, empty database of each engine."""
    if request.param == "sqlite":
        yield f"sqlite:///{tmp_path / 'db.sqlite3'}"
        return
    why = postgres_reachable()
    if why:
        pytest.skip(why)
    name, url = create_pg_database()
    try:
        yield url
    finally:
        drop_pg_database(name)


@pytest.fixture
def settings(tmp_path, database_url) -> Settings:
    return fast_settings(tmp_path / "data", database_url)


@pytest.fixture
def db(settings):
    database = open_database(settings)
    yield database
    database.dispose()


@pytest.fixture
def tokens(db) -> dict[str, str]:
    """One token per role: {role: secret}."""
    out = {}
    with db.write() as session:
        for role in Role:
            _, out[role.value] = create_token(session, role, f"test {role.value}")
    return out


@pytest.fixture
def client(settings, db, tokens):
    from fastapi.testclient import TestClient

    from gaitlab.app.api.main import create_app

    app = create_app(settings)
    with TestClient(app, raise_server_exceptions=False) as test_client:
        test_client.headers["Authorization"] = f"Bearer {tokens['admin']}"
        yield test_client
    app.state.db.dispose()
