"""The caches on the report path, on both engines: a subject's JSON report is served from an
in-process cache only while its version (gaitlab.app.services.reports.subject_report_version) is unchanged, its
ETag answers If-None-Match with 304 only then, and a token checked once is trusted for
`token_cache_s` at most (a revoked token is refused once that has passed)."""

from __future__ import annotations

import json

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import event

from gaitlab.app.api.main import create_app
from gaitlab.app.core.cache import LruCache
from gaitlab.app.core.security import create_token, revoke_token
from gaitlab.app.db.models import Fit, Role, Subject
from gaitlab.app.db.setup import open_database
from gaitlab.app.jobs.worker import drain
from gaitlab.app.services.reports import subject_report
from tests.app.api.test_api import assert_problem, new_subject, upload

from svc_helpers import auth


def _report(client, code, **headers):
    r = client.get(f"/subjects/{code}/report", headers=headers)
    assert r.status_code == 200, r.text
    return r.headers["etag"], r.json()


def _fresh(db, code) -> dict:
    """The report built from the database now, bypassing every cache."""
    with db.read() as session:
        return json.loads(json.dumps(subject_report(session, code)))


def _add_fit(settings, code) -> int:
    """Store a fit the way a worker in another process does: through its own engine."""
    other = open_database(settings)
    try:
        with other.write() as session:
            subject = session.query(Subject).filter_by(code=code).one()
            fit = Fit(
                subject_id=subject.id,
                model="sum",
                document={},
                provenance={},
                summary={"rms": {"segment_angles_deg": {"hat": 1.5}}, "cost": {"total": 2.0}},
            )
            session.add(fit)
            session.flush()
            return fit.id
    finally:
        other.dispose()


def test_the_report_follows_trials_processing_and_fits_at_once(client, settings, db):
    code = new_subject(client)
    first_tag, first = _report(client, code)
    assert first["trials"] == [] and first["fits"] == []
    assert _report(client, code) == (first_tag, first)  # unchanged: same version

    trial = upload(client, code, "PiG_Motion3_FF.c3d").json()
    queued_tag, queued = _report(client, code)
    assert queued_tag != first_tag
    assert [(t["trial_id"], t["state"]) for t in queued["trials"]] == [(trial["trial_id"], "queued")]

    assert drain(settings) == 1  # the worker processes it
    processed_tag, processed = _report(client, code)
    assert processed_tag not in (first_tag, queued_tag)
    assert processed["trials"][0]["state"] == "processed" and processed["trials"][0]["summary"]
    assert processed == _fresh(db, code)

    fit_id = _add_fit(settings, code)
    fitted_tag, fitted = _report(client, code)
    assert fitted_tag != processed_tag
    assert [f["fit_id"] for f in fitted["fits"]] == [fit_id]
    assert fitted["fits"][0]["rms"] == {"segment_angles_deg": {"hat": 1.5}}
    assert fitted == _fresh(db, code)


def test_a_failed_processing_job_shows_in_the_report(client, db):
    code = new_subject(client)
    upload(client, code, "PiG_Calibration3_FF.c3d", kind="static")
    _, before = _report(client, code)
    job_id = before["trials"][0]["job_id"]
    assert client.post(f"/jobs/{job_id}/cancel").json()["state"] == "failed"
    _, after = _report(client, code)
    assert after["trials"][0]["state"] == "failed" and after["trials"][0]["error"] == "cancelled"
    assert after == _fresh(db, code)


def test_etag_gives_304_only_while_the_report_is_unchanged(client, settings):
    code = new_subject(client)
    tag, _ = _report(client, code)
    for sent in (tag, f"W/{tag}", f'"other", {tag}', "*"):
        r = client.get(f"/subjects/{code}/report", headers={"If-None-Match": sent})
        assert r.status_code == 304 and r.content == b"" and r.headers["etag"] == tag, sent
        assert r.headers["cache-control"] == "no-store"
    assert client.get(f"/subjects/{code}/report", headers={"If-None-Match": '"other"'}).status_code == 200
    assert_problem(
        client.get(f"/subjects/{code}/report", headers={"If-None-Match": tag, "Authorization": ""}), 401
    )
    assert_problem(client.get("/subjects/NOPE/report", headers={"If-None-Match": "*"}), 404)

    _add_fit(settings, code)
    changed = client.get(f"/subjects/{code}/report", headers={"If-None-Match": tag})
    assert changed.status_code == 200 and changed.headers["etag"] != tag
    assert len(changed.json()["fits"]) == 1


def _statements(engine) -> list[str]:
    seen: list[str] = []
    event.listen(engine, "before_cursor_execute", lambda _c, _k, statement, *_: seen.append(statement))
    return seen


def test_an_unchanged_report_is_answered_without_a_query_on_sqlite(client, settings):
    """SQLite's change stamp (PRAGMA data_version) stands in for the version query while no
    connection of any process has committed; a commit by another engine (a worker) ends that."""
    app = client.app
    if not app.state.db.sqlite:
        pytest.skip("PostgreSQL has no change stamp: every GET reads the report's version")
    code = new_subject(client)
    tag, report = _report(client, code)
    seen = _statements(app.state.db.engine)
    assert _report(client, code) == (tag, report)
    assert client.get(f"/subjects/{code}/report", headers={"If-None-Match": tag}).status_code == 304
    assert seen == []  # no version query, no token look-up (cached)

    _add_fit(settings, code)  # another engine's commit
    fitted_tag, fitted = _report(client, code)
    assert fitted_tag != tag and len(fitted["fits"]) == 1
    assert any("UNION ALL" in statement for statement in seen)  # the version was read again


class FakeClock:
    def __init__(self):
        self.now = 1000.0

    def __call__(self) -> float:
        return self.now


def _app_client(settings, **changes):
    app = create_app(settings.with_overrides(**changes))
    return app, TestClient(app, raise_server_exceptions=False)


def test_a_revoked_token_is_refused_once_the_cache_time_has_passed(settings, db):
    with db.write() as session:
        token, secret = create_token(session, Role.ci, "to revoke")
    app, client = _app_client(settings, token_cache_s=5.0)
    clock = app.state.principals.clock = FakeClock()
    with client:
        assert client.get("/subjects", headers=auth(secret)).status_code == 200
        with db.write() as session:
            assert revoke_token(session, token.id)
        clock.now += 4.9  # still trusted: the documented bound
        assert client.get("/subjects", headers=auth(secret)).status_code == 200
        clock.now += 0.1
        assert_problem(client.get("/subjects", headers=auth(secret)), 401)
        clock.now += 100  # a refusal is never cached as a pass
        assert_problem(client.get("/subjects", headers=auth(secret)), 401)
    app.state.db.dispose()


def test_without_a_token_cache_revocation_is_immediate(settings, db):
    with db.write() as session:
        token, secret = create_token(session, Role.clinician, "to revoke")
    app, client = _app_client(settings, token_cache_s=0.0)
    with client:
        assert client.get("/subjects", headers=auth(secret)).status_code == 200
        with db.write() as session:
            assert revoke_token(session, token.id)
        assert_problem(client.get("/subjects", headers=auth(secret)), 401)
    app.state.db.dispose()


def test_lru_cache_evicts_the_least_recently_used_and_expires_entries():
    clock = FakeClock()
    cache = LruCache(2, ttl_s=10.0, clock=clock)
    cache.put("a", 1)
    cache.put("b", 2)
    assert cache.get("a") == 1  # "b" is now the least recently used
    cache.put("c", 3)
    assert (cache.get("a"), cache.get("b"), cache.get("c")) == (1, None, 3)
    clock.now += 10.0
    assert cache.get("a") is None and cache.get("c") is None
    never = LruCache(5, ttl_s=0.0)
    never.put("a", 1)
    assert never.get("a") is None
