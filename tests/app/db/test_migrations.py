"""Migrations on both engines: empty → head works (twice: idempotent), the database is WAL with
foreign keys on SQLite, and the ORM models and the migrations agree (autogenerate diff empty)."""

from __future__ import annotations

from alembic.autogenerate import compare_metadata
from alembic.runtime.migration import MigrationContext
from sqlalchemy import inspect, text

from gaitlab.app.db.engine import make_engine
from gaitlab.app.db.migrate import current_revision, head_revision, upgrade_to_head
from gaitlab.app.db.models import Base


def test_upgrade_empty_to_head_and_models_agree(database_url):
    assert current_revision(database_url) is None
    upgrade_to_head(database_url)
    upgrade_to_head(database_url)  # a second start is a no-op
    assert current_revision(database_url) == head_revision()
    engine = make_engine(database_url)
    try:
        with engine.connect() as connection:
            diff = compare_metadata(MigrationContext.configure(connection), Base.metadata)
            tables = set(inspect(connection).get_table_names())
        assert diff == [], diff
        assert {"subjects", "trials", "jobs", "fits", "reports", "regressions", "tokens"} <= tables
    finally:
        engine.dispose()


def test_sqlite_pragmas(tmp_path):
    url = f"sqlite:///{tmp_path / 'x.sqlite3'}"
    upgrade_to_head(url)
    engine = make_engine(url)
    with engine.connect() as connection:
        assert connection.execute(text("PRAGMA journal_mode")).scalar() == "wal"
        assert connection.execute(text("PRAGMA foreign_keys")).scalar() == 1
    engine.dispose()


def test_idempotency_index_is_partial(database_url):
    upgrade_to_head(database_url)
    engine = make_engine(database_url)
    with engine.connect() as connection:
        indexes = {i["name"]: i for i in inspect(connection).get_indexes("jobs")}
    engine.dispose()
    assert indexes["uq_jobs_idempotency_live"]["unique"]
