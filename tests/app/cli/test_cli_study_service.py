"""`gaitlab study MANIFEST --url URL`: the same study through a real running service (`gaitlab
serve` with its worker): subjects created, trials uploaded, fits queued and downloaded into the
study folder with the same report; a subject the service cannot fit is named with its reason; a
second run, and `gaitlab study import`, find the same jobs (nothing redone); the subjects are the
service's cohort."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import httpx
import pytest

from gaitlab.app.cli.main import main

from svc_helpers import Server

COHORT = Path(__file__).resolve().parents[2] / "data" / "cohort"


@pytest.fixture
def server(settings):
    if settings.url.startswith("postgresql"):
        pytest.skip("proven on SQLite: a real fit takes a while on this machine")
    s = Server(settings.with_overrides(job_time_limit_s=900.0))
    s.start()
    yield s
    s.stop()


def _study(args: list[str], log: Path) -> int:
    with open(log, "w") as handle:
        saved, sys.stderr = sys.stderr, handle
        try:
            return main(["study", *args])
        finally:
            sys.stderr = saved


@pytest.mark.slow
def test_a_study_through_the_service(server, settings, tmp_path):
    manifest = tmp_path / "two.csv"
    manifest.write_text(
        "subject,height_m,mass_kg,static,trial\n"
        f"HC036A,1.34,33.0,{COHORT / 'HC036A01.c3d'},{COHORT / 'HC036A10.c3d'}\n"
        f"BADTRIAL,1.40,35.0,,{COHORT / 'HC033A01.c3d'}\n"
    )
    token = settings.admin_token_path.read_text().strip()
    study, log = tmp_path / "study", tmp_path / "log.txt"
    args = [str(manifest), "-o", str(study), "--url", server.url, "--token", token]
    assert _study(args, log) == 1, log.read_text()
    err = log.read_text()
    assert "BADTRIAL failed:" in err and "no usable half cycle" in err
    fit = json.loads((study / "fits" / "HC036A.sum.service.json").read_text())
    assert fit["schema"] == "gaitlab.fit.v1" and fit["subject_id"] == "HC036A" and "fit_id" in fit
    report = json.loads((study / "report" / "sum" / "cohort.json").read_text())
    assert [r["subject_id"] for r in report["table_6_1"]] == ["HC036A"] and list(report["failures"]) == [
        "BADTRIAL"
    ]
    with httpx.Client(base_url=server.url, headers={"Authorization": f"Bearer {token}"}) as client:
        cohort = client.get("/cohort/report").json()
        fitted = {r["subject_id"] for r in cohort["subjects"] if r["fit_id"] is not None}
        assert fitted == {"HC036A"}
        jobs_before = client.get("/subjects/HC036A").json()["fits"]
    assert _study(args, log) == 1  # again: the same jobs, nothing redone
    with httpx.Client(base_url=server.url, headers={"Authorization": f"Bearer {token}"}) as client:
        assert client.get("/subjects/HC036A").json()["fits"] == jobs_before
    assert json.loads((study / "fits" / "HC036A.sum.service.json").read_text())["fit_id"] == fit["fit_id"]
    # a study folder imported into the service: the same subjects, found, and the same fits
    assert _study(["import", str(study), "--url", server.url, "--token", token], log) == 1
    assert "the subjects are the service's cohort" in log.read_text()
    with httpx.Client(base_url=server.url, headers={"Authorization": f"Bearer {token}"}) as client:
        assert client.get("/subjects/HC036A").json()["fits"] == jobs_before
