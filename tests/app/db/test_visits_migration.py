"""The visits migration on both engines: a database with subjects and trials from before visits
existed comes out with one visit per subject holding all its trials (dated its first upload)."""

from __future__ import annotations

from alembic import command
from sqlalchemy import text

from gaitlab.app.db.engine import make_engine
from gaitlab.app.db.migrate import alembic_config, upgrade_to_head


def _upgrade(url: str, revision: str) -> None:
    config = alembic_config(url)
    engine = make_engine(url)
    try:
        with engine.begin() as connection:
            config.attributes["connection"] = connection
            command.upgrade(config, revision)
    finally:
        engine.dispose()


def test_existing_trials_get_one_visit_per_subject(database_url):
    _upgrade(database_url, "0002")
    engine = make_engine(database_url)
    with engine.begin() as c:
        for sid, code in ((1, "A"), (2, "B"), (3, "EMPTY")):
            c.execute(
                text(
                    "INSERT INTO subjects (id, code, height_m, mass_kg, document, created_at) "
                    "VALUES (:i, :c, 1.7, 70, '{}', '2026-01-01 10:00:00+00:00')"
                ),
                {"i": sid, "c": code},
            )
        for tid, sid, day in ((1, 1, "2026-02-03"), (2, 1, "2026-02-05"), (3, 2, "2026-04-01")):
            c.execute(
                text(
                    "INSERT INTO trials (id, subject_id, sha256, kind, file_name, size_bytes, "
                    "file_format, state, created_at) VALUES (:t, :s, :h, 'walk', 'w.c3d', 1, "
                    "'c3d', 'queued', :d)"
                ),
                {"t": tid, "s": sid, "h": str(tid) * 64, "d": f"{day} 09:30:00+00:00"},
            )
    engine.dispose()
    upgrade_to_head(database_url)
    engine = make_engine(database_url)
    with engine.connect() as c:
        visits = c.execute(text("SELECT subject_id, visit_date, label FROM visits ORDER BY subject_id")).all()
        placed = dict(
            c.execute(
                text("SELECT t.id, v.subject_id FROM trials t JOIN visits v ON v.id = t.visit_id")
            ).all()
        )
    engine.dispose()
    assert [(s, str(d)) for s, d, _ in visits] == [(1, "2026-02-03"), (2, "2026-04-01")]
    assert placed == {1: 1, 2: 1, 3: 2}
