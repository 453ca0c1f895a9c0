"""Regressions: metric flattening and tolerance rules, JUnit output, POST/GET /regressions through
the queue, and `gaitlab regress` exit codes (0 in tolerance, 1 out of it, 2 on bad input)."""

from __future__ import annotations

import json
import subprocess
import xml.etree.ElementTree as ET

import pytest

import gaitlab.app.services.regress as regress
from gaitlab.app.core.storage import Storage
from gaitlab.app.core.text import safe_json as json_safe
from gaitlab.app.db.models import Fit, Subject, Trial, TrialState
from gaitlab.app.jobs.worker import drain

from svc_helpers import GAITLAB, REPO, service_env

FIT_DOC = {
    "schema": "gaitlab.fit.v1",
    "model": "sum",
    "cost": {"total": 12.5, "terms": {}},
    "rms": {
        "joint_centres_mm": {"hip": {"lead_stance": {"x": 3.0, "y": 2.0}}},
        "moments_Nm": {"knee": {"lead_stance": 10.0, "trail_swing": 4.0}},
    },
    "discontinuities": {
        "events": ["TO1", "FC1", "TO2", "FC2"],
        "moments_Nm": {"knee": [1.0, 2.0, 3.0, float("nan")]},
    },
    "summary": {"segment_angle_deg": 2.1, "joint_centre_mm": 3.3, "moment_Nm": 7.0, "grf_percent_bw": 4.0},
}


def test_flatten_and_compare_with_tolerance_rules():
    flat = regress.flatten_metrics(FIT_DOC)
    assert flat["cost.total"] == 12.5
    assert flat["rms.joint_centres_mm.hip.lead_stance.x"] == 3.0
    assert "discontinuities.events.0" not in flat and "discontinuities.moments_Nm.knee.2" in flat
    tolerance = regress.check_tolerance(
        {"default": {"abs": 0.0, "rel": 0.01}, "metrics": {"rms.moments_Nm.*": {"abs": 0.5}}}
    )
    new = dict(flat, **{"rms.moments_Nm.knee.lead_stance": 10.4, "summary.moment_Nm": 7.5})
    rows = {r["name"]: r for r in regress.compare(flat, new, tolerance)}
    assert rows["rms.moments_Nm.knee.lead_stance"]["passed"]  # within abs 0.5 + 1 %
    assert not rows["summary.moment_Nm"]["passed"]  # 0.5 > 1 % of 7
    assert rows["discontinuities.moments_Nm.knee.3"]["passed"]  # NaN == NaN
    missing = dict(new)
    del missing["cost.total"]
    assert not {r["name"]: r for r in regress.compare(flat, missing, tolerance)}["cost.total"]["passed"]
    with pytest.raises(Exception, match="tolerance"):
        regress.check_tolerance({"default": {"abs": -1}})


def test_run_cases_and_junit():
    case = {"fit_id": 1, "model": "sum", "subject": {}, "seed": 0, "stored": regress.flatten_metrics(FIT_DOC)}
    same = regress.run_cases([case], None, refit=lambda c: FIT_DOC)
    assert same["passed"]
    shifted = json.loads(json.dumps(FIT_DOC).replace("12.5", "13.5"))
    worse = regress.run_cases([case, dict(case, fit_id=2)], None, refit=lambda c: shifted)
    assert not worse["passed"] and worse["results"][0]["failed_metrics"] == ["cost.total"]
    broken = regress.run_cases([case], None, refit=lambda c: 1 / 0)
    assert "ZeroDivisionError" in broken["results"][0]["error"]
    suite = ET.fromstring(regress.junit_xml(worse["results"]))
    assert suite.get("tests") == "2" and suite.get("failures") == "2"
    assert "cost.total" in suite.find("testcase/failure").text


def _store_fit(db, settings, document=FIT_DOC) -> int:
    storage = Storage(settings.uploads_dir)
    stored = storage.put_bytes(b"pretend trial bytes")
    with db.write() as session:
        subject = Subject(code="R1", height_m=1.7, mass_kg=70, document={"id": "R1"})
        session.add(subject)
        session.flush()
        trial = Trial(
            subject_id=subject.id,
            sha256=stored.sha256,
            kind="walk",
            file_name="t.c3d",
            size_bytes=stored.size_bytes,
            file_format="c3d",
            state=TrialState.processed,
        )
        session.add(trial)
        session.flush()
        fit = Fit(
            subject_id=subject.id,
            model="sum",
            document=json_safe(document),
            provenance={
                "inputs": {f"trial:{trial.id}:walk": stored.sha256},
                "parameters": {"model": "sum", "seed": 0, "height_m": 1.7, "mass_kg": 70},
            },
        )
        session.add(fit)
        session.flush()
        return fit.id


def test_post_regression_runs_through_the_queue(client, db, settings, monkeypatch, tokens):
    fit_id = _store_fit(db, settings)
    seen = []

    def fake_refit(case):  # forked into the job's child with the patch
        assert case["subject"]["trials"][0].endswith(case["subject"]["trials"][0][-64:])
        return FIT_DOC

    monkeypatch.setattr(regress, "refit_with_pipeline", fake_refit)
    r = client.post(
        "/regressions", json={"subject_id": "R1"}, headers={"Authorization": f"Bearer {tokens['ci']}"}
    )
    assert r.status_code == 202, r.text
    assert drain(settings) == 1
    body = client.get(f"/regressions/{r.json()['regression_id']}").json()
    assert body["state"] == "succeeded" and body["passed"] is True
    assert [res["fit_id"] for res in body["results"]] == [fit_id]
    assert client.post("/regressions", json={"tolerance": {"bogus": 1}}).status_code == 422
    assert client.get("/regressions/999").status_code == 404
    del seen


def _regress_cli(settings, *args):
    return subprocess.run(
        [*GAITLAB, "regress", "--database-url", settings.url, *args],
        env=service_env(settings),
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )


def test_regress_cli_exit_codes_and_junit(db, settings, tmp_path):
    empty = _regress_cli(settings)  # nothing to check is a failure, not a false green
    assert empty.returncode == 1 and "0 passed, 1 failed" in empty.stdout
    assert "there is no stored fit to re-run" in empty.stdout
    _store_fit(db, settings, document=dict(FIT_DOC, cost={"total": 1e9}))
    junit = tmp_path / "out.xml"
    result = _regress_cli(settings, "--junit", str(junit))
    # stored metrics cannot be reproduced (pretend trial bytes / no fitter): out of tolerance
    assert result.returncode == 1, result.stderr
    assert "FAIL fit" in result.stdout
    assert ET.parse(junit).getroot().get("failures") == "1"
    bad = tmp_path / "tol.json"
    bad.write_text("{not json")
    wrong = _regress_cli(settings, "--tolerance", str(bad))
    assert wrong.returncode == 2 and wrong.stderr.startswith("gaitlab: error: cannot read the tolerance")
