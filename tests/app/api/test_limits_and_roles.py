"""Issue 15 on the API, both engines: the body policy (small JSON bodies, uploads only with
credentials), limits in the schemas and OpenAPI, cancel ownership, quotas, re-processing a failed
or cancelled trial, report snapshots stored once, and what an uploader may read."""

from __future__ import annotations

import json

from fastapi.testclient import TestClient

from gaitlab.app.api.main import create_app
from gaitlab.app.api.schemas import MAX_LABEL_CHARS
from gaitlab.app.core.security import create_token
from gaitlab.app.db.models import Fit, Report, Trial, TrialState
from gaitlab.app.db.setup import open_database
from gaitlab.app.jobs.kinds import FIT
from gaitlab.app.jobs.worker import drain
from tests.app.api.test_api import assert_problem, new_subject, upload

from svc_helpers import auth, fast_settings


def test_json_bodies_over_the_json_limit_are_413_before_parsing(client, tokens):
    big = b"[" + b"{}," * 400_000 + b"{}]"  # 1.2 MB
    for headers in ({"Authorization": ""}, auth(tokens["admin"])):
        r = client.post("/subjects", content=big, headers={**headers, "content-type": "application/json"})
        assert "GAITLAB_MAX_JSON_KB" in assert_problem(r, 413)["detail"]


def test_chunked_json_bodies_are_counted(client):
    def chunks():
        for _ in range(200):
            yield b" " * 8192  # 1.6 MB without Content-Length

    r = client.post(
        "/subjects", content=chunks(), headers={"Authorization": "", "content-type": "application/json"}
    )
    assert_problem(r, 413)


def test_uploads_need_credentials_for_the_upload_limit(client):
    code = new_subject(client)
    data = b"x" * (1100 * 1024)  # over the JSON limit
    r = client.post(
        f"/subjects/{code}/trials", headers={"Authorization": ""}, files={"file": ("a.c3d", data)}
    )
    assert "send your token" in assert_problem(r, 413)["detail"]
    r = client.post(f"/subjects/{code}/trials", headers=auth("glt_wrong"), files={"file": ("a.c3d", data)})
    assert_problem(r, 401)  # the token first, then the body
    assert_problem(upload(client, code, "a.c3d", data=data), 422)  # read, then refused as no C3D


def test_field_lengths_and_counts_are_in_the_schema_and_openapi(client):
    long_label = "L" * (MAX_LABEL_CHARS + 1)
    for markers in ({"LASI": long_label}, {long_label: "LASI"}, {f"M{i}": "X" for i in range(201)}):
        r = client.post("/subjects", json={"id": "S1", "height_m": 1.7, "mass_kg": 70, "markers": markers})
        assert_problem(r, 422)
    r = client.post(
        "/regressions", json={"tolerance": {"metrics": {f"rms.{i}": {"abs": 1} for i in range(501)}}}
    )
    assert_problem(r, 422)
    schemas = client.get("/openapi.json").json()["components"]["schemas"]
    markers = schemas["SubjectIn"]["properties"]["markers"]["anyOf"][0]
    assert markers["maxProperties"] == 200
    assert markers["additionalProperties"]["maxLength"] == MAX_LABEL_CHARS
    assert markers["propertyNames"]["maxLength"] == MAX_LABEL_CHARS
    assert schemas["Tolerance"]["properties"]["metrics"]["maxProperties"] == 500


def _fit_job(db, client, owner_secret) -> int:
    code = new_subject(client, "F1")
    upload(client, code, "PiG_Motion3_FF.c3d")
    r = client.post(f"/subjects/{code}/fits", json={"model": "sum"}, headers=auth(owner_secret))
    assert r.status_code == 202, r.text
    return r.json()["job_id"]


def test_cancel_needs_ownership_or_admin(client, db, tokens):
    job_id = _fit_job(db, client, tokens["clinician"])
    r = client.post(f"/jobs/{job_id}/cancel", headers=auth(tokens["uploader"]))
    assert "another token" in assert_problem(r, 403)["detail"]
    r = client.post(f"/jobs/{job_id}/cancel", headers=auth(tokens["clinician"]))
    assert r.status_code == 200 and r.json()["state"] == "failed"
    job_id = client.post(
        "/subjects/F1/fits", json={"model": "sum", "seed": 1}, headers=auth(tokens["clinician"])
    ).json()["job_id"]
    assert client.post(f"/jobs/{job_id}/cancel").json()["error"] == "cancelled"  # admin


def test_fit_quota_per_token_is_429(client, tokens):
    code = new_subject(client, "Q1")
    upload(client, code, "PiG_Motion3_FF.c3d")
    for seed in range(FIT.policy.quota):
        r = client.post(f"/subjects/{code}/fits", json={"seed": seed}, headers=auth(tokens["clinician"]))
        assert r.status_code == 202
    again = client.post(f"/subjects/{code}/fits", json={"seed": 0}, headers=auth(tokens["clinician"]))
    assert again.status_code == 202  # the same live job again
    r = client.post(f"/subjects/{code}/fits", json={"seed": 99}, headers=auth(tokens["clinician"]))
    assert "quota" in assert_problem(r, 429)["detail"]
    r = client.post(f"/subjects/{code}/fits", json={"seed": 99}, headers=auth(tokens["uploader"]))
    assert r.status_code == 202  # another token's own quota


def test_a_cancelled_trial_can_be_processed_again(client, settings, db):
    code = new_subject(client)
    trial_id = upload(client, code, "PiG_Calibration3_FF.c3d", kind="static").json()["trial_id"]
    assert_problem(client.post(f"/trials/{trial_id}/reprocess"), 409)  # queued: nothing to do
    job_id = client.get(f"/trials/{trial_id}").json()["job_id"]
    client.post(f"/jobs/{job_id}/cancel")
    with db.read() as session:
        assert session.get(Trial, trial_id).state is TrialState.failed  # the stored state too
    assert client.get(f"/trials/{trial_id}").json()["state"] == "failed"
    again = client.post(f"/trials/{trial_id}/reprocess")
    assert again.status_code == 202, again.text
    assert again.json()["job_id"] != job_id
    drain(settings)
    trial = client.get(f"/trials/{trial_id}").json()
    assert trial["state"] == "processed" and trial["error"] is None and trial["result"]
    assert_problem(client.post(f"/trials/{trial_id}/reprocess"), 409)  # processed
    assert_problem(client.post("/trials/999/reprocess"), 404)


def test_identical_report_requests_store_one_snapshot(client, settings, db):
    code = new_subject(client)
    jobs = {client.post(f"/subjects/{code}/report").json()["job_id"] for _ in range(5)}
    assert len(jobs) == 1  # the same version: one job
    for _ in range(3):
        client.post("/cohort/report")
    drain(settings)
    with db.read() as session:
        reports = session.query(Report).all()
    assert sorted(r.kind for r in reports) == ["cohort", "subject"]
    upload(client, code, "PiG_Calibration3_FF.c3d", kind="static")  # the report changes
    assert client.post(f"/subjects/{code}/report").json()["job_id"] not in jobs


def test_an_uploader_reads_no_fit_documents_and_no_curves(client, settings, db, tokens):
    code = new_subject(client)
    trial_id = upload(client, code, "PiG_Calibration3_FF.c3d", kind="static").json()["trial_id"]
    drain(settings)
    with db.write() as session:
        fit = Fit(
            subject_id=session.get(Trial, trial_id).subject_id,
            model="sum",
            document={"schema": "gaitlab.fit.v1"},
            provenance={},
        )
        session.add(fit)
        session.flush()
        fit_id = fit.id
    assert_problem(client.get(f"/fits/{fit_id}", headers=auth(tokens["uploader"])), 403)
    assert client.get(f"/fits/{fit_id}", headers=auth(tokens["clinician"])).status_code == 200
    seen = client.get(f"/trials/{trial_id}", headers=auth(tokens["uploader"])).json()
    assert seen["state"] == "processed" and seen["result"] is None and seen["provenance"] is None
    full = client.get(f"/trials/{trial_id}", headers=auth(tokens["clinician"])).json()
    assert full["result"]["schema"] == "gaitlab.trial.v1"
    for path in (
        f"/trials/{trial_id}/export",
        "/subjects/S01/visits/1/export",
        "/subjects/S01/visits/1/clinical",
    ):  # the curves, other ways
        assert_problem(client.get(path, headers=auth(tokens["uploader"])), 403)


def test_rows_with_lone_surrogates_still_serialise(client, db):
    """Rows written before the queue cleaned its text must not make a route answer 500."""
    code = new_subject(client)
    trial_id = upload(client, code, "PiG_Calibration3_FF.c3d", kind="static").json()["trial_id"]
    with db.write() as session:
        trial = session.get(Trial, trial_id)
        if db.sqlite:  # PostgreSQL refuses such text at all; SQLite's JSON stores the escape
            trial.result = json.loads('{"label": "L\\udcff\\udc80"}')
        trial.state, trial.error = TrialState.failed, "bad label x"
    r = client.get(f"/trials/{trial_id}")
    assert r.status_code == 200, r.text
    if db.sqlite:
        assert r.json()["result"] == {"label": "L\ufffd\ufffd"}


def test_json_limit_is_a_setting(tmp_path, database_url):
    settings = fast_settings(tmp_path / "d", database_url, max_json_kb=1)
    db = open_database(settings)
    with db.write() as session:
        _, secret = create_token(session, "admin")
    app = create_app(settings)
    with TestClient(app, raise_server_exceptions=False) as small:
        r = small.post(
            "/subjects",
            headers=auth(secret),
            json={
                "id": "S1",
                "height_m": 1.7,
                "mass_kg": 70,
                "markers": {f"M{i}": "LASI" * 8 for i in range(40)},
            },
        )
        assert_problem(r, 413)
    app.state.db.dispose()
    db.dispose()


def test_jobs_asked_for_on_the_pages_have_their_owner(client, db, tokens):
    """The pages queue through the same service functions, owned by the signed-in token."""
    from gaitlab.app.db.models import Job, Token
    from gaitlab.app.web import data

    code = new_subject(client)
    upload(client, code, "PiG_Motion3_FF.c3d")
    with db.read() as session:
        owner = session.query(Token).filter(Token.name == "test clinician").one().id
    job_id = data.request_fit(client.app, code, "sum", None, owner)
    with db.read() as session:
        assert session.get(Job, job_id).owner_token_id == owner
