"""The HTTP API contract on both engines (in-process client; the live-server test is
test_e2e_server.py): routes, roles, problem JSON, idempotent uploads and fits."""

from __future__ import annotations

import pytest

from gaitlab.app.jobs.worker import drain
from tests.conftest import real_trial_path

from svc_helpers import auth

PROBLEM_KEYS = {"type", "title", "status", "detail"}


def assert_problem(response, status: int) -> dict:
    assert response.status_code == status, response.text
    assert response.headers["content-type"].startswith("application/problem+json")
    body = response.json()
    assert set(body) >= PROBLEM_KEYS and body["status"] == status and body["detail"]
    return body


def new_subject(client, code="S01") -> str:
    r = client.post(
        "/subjects", json={"schema": "gaitlab.subject.v1", "id": code, "height_m": 1.76, "mass_kg": 74.0}
    )
    assert r.status_code == 201, r.text
    assert r.json() == {"id": code}
    return code


def upload(client, code, name, kind="walk", data=None, filename=None):
    data = data if data is not None else real_trial_path(name).read_bytes()
    return client.post(
        f"/subjects/{code}/trials",
        params={"kind": kind},
        files={"file": (filename or name, data, "application/octet-stream")},
    )


def test_health_needs_no_token(client):
    r = client.get("/health", headers={"Authorization": ""})
    assert r.status_code == 200 and r.json()["status"] == "ok"
    assert r.headers["x-content-type-options"] == "nosniff"


def test_subjects_create_list_get(client):
    new_subject(client, "S01")
    assert_problem(client.post("/subjects", json={"id": "S01", "height_m": 1.7, "mass_kg": 70}), 409)
    listing = client.get("/subjects").json()
    assert [s["id"] for s in listing["subjects"]] == ["S01"]
    one = client.get("/subjects/S01").json()
    assert one["height_m"] == 1.76 and one["trials"] == []
    assert_problem(client.get("/subjects/NOPE"), 404)


@pytest.mark.parametrize(
    "body",
    [
        {"id": "S 1", "height_m": 1.7, "mass_kg": 70},  # not a code
        {"id": "S1", "height_m": -1, "mass_kg": 70},  # impossible height
        {"id": "S1", "height_m": 1.7, "mass_kg": 70, "trials": ["/etc/passwd"]},  # paths refused
        {"id": "S1", "height_m": 1.7},  # missing mass
        {"schema": "gaitlab.subject.v2", "id": "S1", "height_m": 1.7, "mass_kg": 70},
    ],
)
def test_bad_subject_is_422(client, body):
    assert_problem(client.post("/subjects", json=body), 422)


def test_malformed_json_is_422(client):
    r = client.post("/subjects", content=b'{"id": "S1", ', headers={"content-type": "application/json"})
    assert_problem(r, 422)


def test_tokens_and_roles(client, tokens):
    assert_problem(client.get("/subjects", headers={"Authorization": ""}), 401)
    r = client.get("/subjects", headers=auth("glt_not-a-real-token"))
    assert_problem(r, 401)
    assert r.headers["www-authenticate"] == "Bearer"
    assert client.get("/subjects", headers=auth(tokens["clinician"])).status_code == 200
    body = {"id": "S9", "height_m": 1.7, "mass_kg": 70}
    assert_problem(client.post("/subjects", json=body, headers=auth(tokens["clinician"])), 403)
    assert_problem(client.post("/subjects", json=body, headers=auth(tokens["ci"])), 403)
    assert client.post("/subjects", json=body, headers=auth(tokens["uploader"])).status_code == 201
    assert_problem(client.get("/subjects/S9/report", headers=auth(tokens["uploader"])), 403)
    assert_problem(client.post("/regressions", json={}, headers=auth(tokens["clinician"])), 403)


def test_a_browser_without_a_token_is_sent_to_the_report_pages(client):
    no_token = {"Authorization": ""}
    html = {**no_token, "Accept": "text/html,application/xhtml+xml,*/*;q=0.8"}
    page = client.get("/subjects/S 1/report", headers=html, follow_redirects=False)
    assert page.status_code == 303 and page.headers["location"] == "/web/subjects/S%201"
    cohort = client.get("/cohort/report", headers=html, follow_redirects=False)
    assert cohort.status_code == 303 and cohort.headers["location"] == "/web/cohort"
    assert_problem(client.get("/subjects/S1/report", headers=no_token), 401)  # JSON clients: 401


def test_unknown_route_and_method_are_problems(client):
    assert_problem(client.get("/no/such/route"), 404)
    assert_problem(client.delete("/subjects"), 405)
    assert_problem(client.get("/trials/not-a-number"), 422)
    assert_problem(client.get("/trials/99999999999999999999"), 422)
    assert_problem(client.get("/jobs/12345"), 404)
    assert_problem(client.get("/fits/12345"), 404)


def test_upload_same_file_twice_is_same_trial(client, db):
    code = new_subject(client)
    first = upload(client, code, "PiG_Calibration3_FF.c3d", kind="static")
    assert first.status_code == 201, first.text
    again = upload(client, code, "PiG_Calibration3_FF.c3d", kind="static", filename="renamed.c3d")
    assert again.status_code == 200
    assert again.json()["trial_id"] == first.json()["trial_id"]
    assert again.json()["sha256"] == first.json()["sha256"]
    other = new_subject(client, "S02")
    assert_problem(upload(client, other, "PiG_Calibration3_FF.c3d", kind="static"), 409)
    trial = client.get(f"/trials/{first.json()['trial_id']}").json()
    assert trial["state"] == "queued" and trial["kind"] == "static" and trial["format"] == "c3d"


def _stored_files(settings):
    root = settings.uploads_dir
    return sorted(p for p in root.rglob("*") if p.is_file()) if root.exists() else []


@pytest.mark.parametrize("case", ["empty", "random", "truncated", "path_name", "dotdot_name"])
def test_bad_uploads_are_422_and_write_nothing(client, settings, case):
    import os

    code = new_subject(client)
    good = real_trial_path("PiG_Calibration3_FF.c3d").read_bytes()
    data, name = {
        "empty": (b"", "x.c3d"),
        "random": (os.urandom(5000), "x.c3d"),
        "truncated": (good[: len(good) - 700], "x.c3d"),
        "path_name": (good, "../../etc/passwd"),
        "dotdot_name": (good, "..\\evil.c3d"),
    }[case]
    assert_problem(upload(client, code, "x", data=data, filename=name), 422)
    assert _stored_files(settings) == []
    assert client.get(f"/subjects/{code}").json()["trials"] == []


def test_oversized_upload_is_413(tmp_path, database_url):
    from fastapi.testclient import TestClient

    from gaitlab.app.api.main import create_app
    from gaitlab.app.core.security import create_token
    from gaitlab.app.db.setup import open_database

    from svc_helpers import fast_settings

    settings = fast_settings(tmp_path / "d", database_url, max_upload_mb=0.05)
    db = open_database(settings)
    with db.write() as session:
        _, secret = create_token(session, "admin")
    app = create_app(settings)
    with TestClient(app, raise_server_exceptions=False) as client:
        client.headers.update(auth(secret))
        new_subject(client)
        body = assert_problem(upload(client, "S01", "PiG_Calibration3_FF.c3d"), 413)
        assert "limit" in body["detail"]
        assert _stored_files(settings) == []
    app.state.db.dispose()
    db.dispose()


def test_upload_wrong_content_type_and_unknown_subject(client):
    code = new_subject(client)
    assert_problem(client.post(f"/subjects/{code}/trials", json={"file": "abc"}), 415)
    assert_problem(
        client.post(
            f"/subjects/{code}/trials", content=b"abc", headers={"content-type": "application/octet-stream"}
        ),
        415,
    )
    assert_problem(client.post(f"/subjects/{code}/trials", files={"other": ("a", b"abc")}), 422)
    assert_problem(upload(client, "NOBODY", "PiG_Calibration3_FF.c3d"), 404)
    assert_problem(
        client.post(f"/subjects/{code}/trials", params={"kind": "run"}, files={"file": ("a.c3d", b"abc")}),
        422,
    )


def test_processing_real_trials_and_fit_request(client, settings):
    code = new_subject(client)
    static = upload(client, code, "PiG_Calibration3_FF.c3d", kind="static").json()
    walk = upload(client, code, "PiG_Motion3_FF.c3d").json()
    assert drain(settings) == 2
    walk_view = client.get(f"/trials/{walk['trial_id']}").json()
    assert walk_view["state"] == "processed", walk_view["error"]
    result = walk_view["result"]
    assert result["schema"] == "gaitlab.trial.v1" and result["source"]["sha256"] == walk["sha256"]
    assert result["cycle"]["lead_side"] in ("left", "right")
    assert walk_view["provenance"]["inputs"] == {"trial": walk["sha256"], "static": static["sha256"]}
    assert "code_version" in walk_view["provenance"]
    # processed with the subject record's height and mass (the file's agree: no warning)
    parameters = walk_view["provenance"]["parameters"]
    assert (parameters["height_m"], parameters["mass_kg"]) == (1.76, 74.0)
    assert result["body_weight"]["source"] == "subject"
    assert result["body_weight"]["newton"] == pytest.approx(74.0 * 9.81)
    assert 97.0 < result["body_weight"]["grf_mean_vertical_percent_bw"] < 98.0
    job = client.post(f"/subjects/{code}/fits", json={"model": "sum"})
    assert job.status_code == 202
    same = client.post(f"/subjects/{code}/fits", json={"model": "sum"})
    assert same.json() == job.json()  # idempotency key
    other = client.post(f"/subjects/{code}/fits", json={"model": "continuous"})
    assert other.json() != job.json()
    assert_problem(client.post(f"/subjects/{code}/fits", json={"model": "sum", "trial_id": 999}), 404)
    assert_problem(client.post(f"/subjects/{code}/fits", json={"model": "magic"}), 422)
    report = client.get(f"/subjects/{code}/report").json()
    assert report["schema"] == "gaitlab.report.subject.v1"
    assert {t["state"] for t in report["trials"]} == {"processed"}


def test_cancel_a_queued_job(client):
    code = new_subject(client)
    upload(client, code, "PiG_Calibration3_FF.c3d", kind="static")
    job_id = client.get("/trials/1").json()["job_id"]
    cancelled = client.post(f"/jobs/{job_id}/cancel").json()
    assert cancelled["state"] == "failed" and cancelled["error"] == "cancelled"
    assert client.get("/trials/1").json()["state"] == "failed"


def test_html_report_negotiation(client):
    code = new_subject(client)
    r = client.get(f"/subjects/{code}/report", headers={"Accept": "text/html"})
    assert r.status_code in (200, 406)
    if r.status_code == 200:
        assert r.headers["content-type"].startswith("text/html")
    else:
        assert_problem(r, 406)
    assert (
        client.get(f"/subjects/{code}/report", headers={"Accept": "application/json"}).json()["subject"]["id"]
        == code
    )


def test_openapi_documents_every_route(client):
    spec = client.get("/openapi.json").json()
    for path in (
        "/health",
        "/subjects",
        "/subjects/{subject_id}",
        "/subjects/{subject_id}/trials",
        "/trials/{trial_id}",
        "/subjects/{subject_id}/fits",
        "/jobs/{job_id}",
        "/fits/{fit_id}",
        "/subjects/{subject_id}/report",
        "/cohort/report",
        "/regressions",
        "/regressions/{regression_id}",
    ):
        assert path in spec["paths"], path
    assert "Problem" in spec["components"]["schemas"]


def test_hostile_c3d_is_refused_at_upload_with_a_reason(client, settings):
    """A C3D whose header and length agree but whose parameter section is garbage is refused by the
    upload check (the one sniffer's structural check, pipeline.io.read.check_trial_file) with a
    reason, and nothing is stored: no trial, no job."""
    import random

    data = bytearray(real_trial_path("PiG_Calibration3_FF.c3d").read_bytes())
    rng = random.Random(5)
    for offset in range(516, 2048):
        data[offset] = rng.randrange(256)
    code = new_subject(client)
    refused = upload(client, code, "x", data=bytes(data), filename="hostile.c3d")
    assert refused.status_code == 422, refused.text
    assert "parameter" in refused.json()["detail"] and "re-export" in refused.json()["detail"]
    assert drain(settings) == 0
    assert client.get(f"/subjects/{code}").json()["trials"] == []
    assert client.get("/health").status_code == 200


def test_report_snapshots_through_the_queue(client, settings, db):
    from gaitlab.app.db.models import Report

    code = new_subject(client)
    subject_job = client.post(f"/subjects/{code}/report")
    cohort_job = client.post("/cohort/report")
    assert subject_job.status_code == cohort_job.status_code == 202
    assert drain(settings) == 2
    for job in (subject_job, cohort_job):
        body = client.get(f"/jobs/{job.json()['job_id']}").json()
        assert body["state"] == "succeeded", body["error"]
    with db.read() as session:
        kinds = sorted((r.kind, r.document["schema"]) for r in session.query(Report))
    assert kinds == [("cohort", "gaitlab.report.cohort.v1"), ("subject", "gaitlab.report.subject.v1")]
    cohort = client.get("/cohort/report").json()
    assert cohort["subjects"][0]["subject_id"] == code and cohort["tables"] is None


def test_hostile_identifiers_are_4xx_not_5xx(client):
    """NUL bytes and huge numbers never reach the database (PostgreSQL refuses both)."""
    assert_problem(client.get("/subjects/a%00b"), 404)
    assert_problem(client.get("/subjects/a%00b/report"), 404)
    assert_problem(client.post("/regressions", json={"fit_ids": [10**30]}), 422)
    assert_problem(client.post("/regressions", json={"subject_id": "x\u0000"}), 422)
    assert_problem(client.post("/subjects", json={"id": "S1\u0000", "height_m": 1.7, "mass_kg": 70}), 422)


def test_a_subject_processing_could_not_take_is_refused_at_creation(client):
    """The API's height and mass ranges are processing's (gaitlab.pipeline.body.subject_size): a subject outside
    them is a 422 now, not a failed processing job after each upload."""
    for height_m, mass_kg in ((0.4, 70.0), (2.7, 70.0), (1.7, 5.0)):
        assert_problem(
            client.post("/subjects", json={"id": "S-range", "height_m": height_m, "mass_kg": mass_kg}), 422
        )
    assert (
        client.post("/subjects", json={"id": "S-range", "height_m": 0.6, "mass_kg": 11.0}).status_code == 201
    )


def test_a_write_commits_before_its_response_is_sent(client, monkeypatch):
    """The write session commits before the response starts (FastAPI ≥ 0.118 runs a yield
    dependency's exit after sending by default): a client told 201 can read its record at once
    (the end-to-end test saw GET /jobs/{id} 404 right after the 202), and a failed commit can
    never follow a 2xx. Checked on the real app over raw ASGI, the order of the real COMMIT and of
    the first message sent."""
    import asyncio
    import json as json_module

    from sqlalchemy.orm.session import SessionTransaction

    events, original = [], SessionTransaction.commit

    def recording_commit(self, *args, **kwargs):
        if not self.nested:
            events.append("commit")
        return original(self, *args, **kwargs)

    body = json_module.dumps({"id": "S-order", "height_m": 1.7, "mass_kg": 70.0}).encode()
    scope = {
        "type": "http",
        "asgi": {"version": "3.0"},
        "http_version": "1.1",
        "method": "POST",
        "scheme": "http",
        "path": "/subjects",
        "raw_path": b"/subjects",
        "query_string": b"",
        "root_path": "",
        "server": ("testserver", 80),
        "client": ("127.0.0.1", 5000),
        "headers": [
            (b"host", b"testserver"),
            (b"content-type", b"application/json"),
            (b"content-length", str(len(body)).encode()),
            (b"authorization", client.headers["Authorization"].encode()),
        ],
    }

    async def receive():
        return {"type": "http.request", "body": body, "more_body": False}

    async def send(message):
        if message["type"] == "http.response.start":
            events.append(f"response {message['status']}")

    assert client.get("/subjects").status_code == 200  # the token is checked (and cached)
    monkeypatch.setattr(SessionTransaction, "commit", recording_commit)
    asyncio.run(client.app(scope, receive, send))
    assert events[-1] == "response 201" and "commit" in events  # before the fix: 201, then COMMIT
    assert client.get("/subjects/S-order").status_code == 200
