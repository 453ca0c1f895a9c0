"""A client we did not write: schemathesis, run against the live server's /openapi.json (real
uvicorn, SQLite, an admin token, a subject and a trial so that ids exist), finds no 5xx, no
undocumented status code, no response that breaks its schema and no wrong content type.
Bounded: 10 examples per operation, a fixed seed, no stateful phase."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import httpx
import pytest

from tests.conftest import real_trial_path

from svc_helpers import Server, fast_settings

CHECKS = "not_a_server_error,status_code_conformance,content_type_conformance,response_schema_conformance"


def schemathesis_cli() -> list[str]:
    exe = Path(sys.executable).with_name("schemathesis")
    if exe.exists():
        return [str(exe)]
    if shutil.which("schemathesis"):
        return ["schemathesis"]
    pytest.skip("schemathesis (test extra) is not installed")


@pytest.mark.slow
def test_schemathesis_finds_nothing(tmp_path):
    cli = schemathesis_cli()
    # No worker runs here, so the fits schemathesis asks for stay queued, and /health would rightly
    # answer 503 ("jobs wait, no worker alive") once 3 heartbeats have passed: a long heartbeat
    # keeps that check quiet for the run (its 503 shape is tested in test_supervision.py).
    settings = fast_settings(
        tmp_path / "data", f"sqlite:///{tmp_path / 'db.sqlite3'}", heartbeat_s=600.0, lease_s=1800.0
    )
    server = Server(settings, workers=0).start()
    try:
        token = settings.admin_token_path.read_text().strip()
        headers = {"Authorization": f"Bearer {token}"}
        with httpx.Client(base_url=server.url, headers=headers, timeout=30) as client:
            client.post("/subjects", json={"id": "S1", "height_m": 1.7, "mass_kg": 70})
            with open(real_trial_path("PiG_Calibration3_FF.c3d"), "rb") as f:
                client.post("/subjects/S1/trials", files={"file": ("s.c3d", f)}, params={"kind": "static"})
        result = subprocess.run(
            [
                *cli,
                "run",
                f"{server.url}/openapi.json",
                "-H",
                f"Authorization: Bearer {token}",
                "--checks",
                CHECKS,
                "--max-examples",
                "10",
                "--seed",
                "1",
                "--workers",
                "1",
                "--phases",
                "examples,coverage,fuzzing",
                "--generation-database",
                "none",
                "--no-color",
                "--request-timeout",
                "20",
            ],
            cwd=tmp_path,
            capture_output=True,
            text=True,
            timeout=400,
            check=False,
        )
    finally:
        server.stop()
    assert result.returncode == 0, result.stdout[-6000:] + result.stderr[-2000:]
    assert "generated" in result.stdout
