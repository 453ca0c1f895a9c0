"""Fixtures for the service tests: a real database per test on each engine (a SQLite file in a
tmp dir; a fresh PostgreSQL database created and dropped around the test), settings with short
leases, and an API client with tokens for each role. Plain helpers: svc_helpers.py.

A test that asks for `database_url` alone gets an EMPTY database (the migration tests start from
nothing). A test that uses `settings` (so `db`, `tokens`, `client`) is about the service, which
migrates any database to head first: on PostgreSQL its database is a copy of one migrated once
per session (CREATE DATABASE … TEMPLATE: ~0.05 s, where running the migrations takes 0.2–0.4 s
a test). SQLite files are always new and migrated by the service itself."""

from __future__ import annotations

import pytest

from gaitlab.app.core.config import Settings
from gaitlab.app.core.security import create_token
from gaitlab.app.db.migrate import upgrade_to_head
from gaitlab.app.db.models import Role
from gaitlab.app.db.setup import open_database

from svc_helpers import create_pg_database, drop_pg_database, fast_settings, postgres_reachable


@pytest.fixture(scope="session")
def pg_migrated_template():
    """The name of a PostgreSQL database migrated to head once per session, to copy (nobody stays
    connected to it: PostgreSQL copies only an idle database); dropped at the end."""
    name, url = create_pg_database(prefix="gaitlab_template")
    try:
        upgrade_to_head(url)  # disposes its engine: no connection is left open
        yield name
    finally:
        drop_pg_database(name)


@pytest.fixture(params=["sqlite", pytest.param("postgres", marks=pytest.mark.postgres)])
def database_url(request, tmp_path):
    """A real database of each engine: empty, or (PostgreSQL, for tests that use `settings`)
    already at the newest schema (see the module docstring)."""
    if request.param == "sqlite":
        yield f"sqlite:///{tmp_path / 'db.sqlite3'}"
        return
    why = postgres_reachable()
    if why:
        pytest.skip(why)
    template = request.getfixturevalue("pg_migrated_template") if "settings" in request.fixturenames else None
    name, url = create_pg_database(template)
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
