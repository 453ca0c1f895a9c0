"""Visits and the CRUD of subjects, visits and trials over the API, on both engines, with real C3D
files: which visit an upload joins (the file's own TRIAL:DATE, a chosen visit, else the latest),
corrections, moving a wrong upload, and admin-only deletes that leave their trail."""

from __future__ import annotations

import logging
from pathlib import Path

import ezc3d

from gaitlab.app.services.c3d_date import c3d_date, parse_date_value
from tests.app.api.test_api import assert_problem, new_subject, upload
from tests.conftest import real_trial_path

from svc_helpers import auth


def dated_copy(tmp_path: Path, name: str, value) -> bytes:
    """A real C3D with a TRIAL:DATE parameter added (as Vicon and Motion writers store it)."""
    c3d = ezc3d.c3d(str(real_trial_path(name)))
    c3d.add_parameter("TRIAL", "DATE", value)
    out = tmp_path / f"dated-{name}"
    c3d.write(str(out))
    return out.read_bytes()


def test_dates_read_from_c3d_parameters(tmp_path):
    (tmp_path / "a.c3d").write_bytes(dated_copy(tmp_path, "PiG_Calibration3_FF.c3d", [2026, 3, 2]))
    assert str(c3d_date(str(tmp_path / "a.c3d"))) == "2026-03-02"
    assert c3d_date(str(real_trial_path("PiG_Calibration3_FF.c3d"))) is None  # the file has none
    assert str(parse_date_value(["2025-11-20"])) == "2025-11-20"
    assert str(parse_date_value("20/11/2025")) == "2025-11-20"
    assert parse_date_value([2025, 13, 40]) is None and parse_date_value("") is None
    assert parse_date_value([2999, 1, 1]) is None  # in the future: not a date


def test_upload_joins_the_visit_of_the_files_date(client, tmp_path):
    code = new_subject(client)
    dated = dated_copy(tmp_path, "PiG_Calibration3_FF.c3d", [2026, 3, 2])
    first = upload(client, code, "x", kind="static", data=dated, filename="static.c3d")
    assert first.status_code == 201, first.text
    visits = client.get(f"/subjects/{code}/visits").json()
    assert [(v["date"], v["trial_count"]) for v in visits] == [("2026-03-02", 1)]
    assert first.json()["visit_id"] == visits[0]["visit_id"]
    # an undated file joins the latest visit; a chosen visit wins
    later = client.post(
        f"/subjects/{code}/visits",
        json={"date": "2026-06-10", "label": "post-op", "notes": "6 weeks after SEMLS"},
    )
    assert later.status_code == 201 and later.json()["label"] == "post-op"
    walk = upload(client, code, "PiG_Motion3_FF.c3d")
    assert walk.json()["visit_id"] == later.json()["visit_id"]
    listing = client.get(f"/subjects/{code}").json()
    assert {t["trial_id"]: t["visit_id"] for t in listing["trials"]} == {
        first.json()["trial_id"]: visits[0]["visit_id"],
        walk.json()["trial_id"]: later.json()["visit_id"],
    }
    bad = client.post(
        f"/subjects/{code}/trials",
        params={"visit_id": 999999},
        files={"file": ("w.c3d", real_trial_path("walk.c3d").read_bytes())},
    )
    assert_problem(bad, 404)


def test_edit_visits_subjects_and_move_a_wrong_upload(client):
    code, other = new_subject(client, "S01"), new_subject(client, "S02")
    trial = upload(client, code, "PiG_Motion3_FF.c3d").json()
    visit_id = trial["visit_id"]
    edited = client.patch(
        f"/subjects/{code}/visits/{visit_id}", json={"label": "pre-op", "date": "2026-01-05"}
    )
    assert (
        edited.status_code == 200 and edited.json()["label"] == "pre-op" and edited.json()["trial_count"] == 1
    )
    assert_problem(client.patch(f"/subjects/{code}/visits/{visit_id}", json={"date": "1850-01-01"}), 400)
    fixed = client.patch(f"/subjects/{code}", json={"height_m": 1.80, "mass_kg": 75.5})
    assert fixed.status_code == 200 and fixed.json()["height_m"] == 1.80 and fixed.json()["mass_kg"] == 75.5
    assert_problem(client.patch(f"/subjects/{code}", json={"height_m": 9.0}), 422)
    assert_problem(client.patch(f"/subjects/{code}", json={"id": other}), 409)
    moved = client.patch(f"/trials/{trial['trial_id']}", json={"subject_id": other, "kind": "walk"})
    assert moved.status_code == 200 and moved.json()["subject_id"] == other
    assert client.get(f"/trials/{trial['trial_id']}").json()["subject_id"] == other
    assert [v["trial_count"] for v in client.get(f"/subjects/{other}/visits").json()] == [1]
    renamed = client.patch(f"/subjects/{code}", json={"id": "S01-corrected"})
    assert renamed.json()["id"] == "S01-corrected"
    assert_problem(client.get(f"/subjects/{code}"), 404)


def test_deletes_are_admin_only_and_keep_their_trail(client, tokens, caplog):
    code = new_subject(client)
    static = upload(client, code, "PiG_Calibration3_FF.c3d", kind="static").json()
    walk = upload(client, code, "PiG_Motion3_FF.c3d").json()
    for role in ("uploader", "clinician", "ci"):
        assert_problem(client.delete(f"/trials/{walk['trial_id']}", headers=auth(tokens[role])), 403)
        assert_problem(client.delete(f"/subjects/{code}", headers=auth(tokens[role])), 403)
    assert_problem(client.delete(f"/subjects/{code}/visits/{walk['visit_id']}"), 409)  # has trials
    with caplog.at_level(logging.INFO, logger="gaitlab.audit"):
        assert client.delete(f"/trials/{walk['trial_id']}").status_code == 204
    assert_problem(client.get(f"/trials/{walk['trial_id']}"), 404)
    assert any(
        "action=trial.delete" in r.getMessage() and walk["sha256"] in r.getMessage() for r in caplog.records
    )
    gone = client.delete(f"/subjects/{code}")
    assert gone.status_code == 200 and [t["sha256"] for t in gone.json()["trials"]] == [static["sha256"]]
    assert_problem(client.get(f"/subjects/{code}"), 404)
    trail = client.get("/deletions").json()
    assert [(d["kind"], d["subject_id"]) for d in trail] == [("subject", code), ("trial", code)]
    assert trail[1]["detail"]["sha256"] == walk["sha256"] and trail[0]["role"] == "admin"
    assert_problem(client.get("/deletions", headers=auth(tokens["clinician"])), 403)
    # the same file can go to the right subject now
    again = new_subject(client, "S02")
    assert upload(client, again, "PiG_Motion3_FF.c3d").status_code == 201


def test_empty_visit_delete(client):
    code = new_subject(client)
    visit = client.post(f"/subjects/{code}/visits", json={"label": "typo"}).json()
    assert client.delete(f"/subjects/{code}/visits/{visit['visit_id']}").status_code == 204
    assert client.get(f"/subjects/{code}/visits").json() == []
    assert_problem(client.delete(f"/subjects/{code}/visits/{visit['visit_id']}"), 404)
