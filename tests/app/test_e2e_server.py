"""End to end over HTTP against a real `gaitlab serve` (uvicorn + a worker) on a free loopback
port, on each engine: first start writes the admin token; create a subject, upload a real static
and walking trial, see them processed, ask for a fit, poll the job, read the fit (or its failure
reason) and the report; restart the server: everything is still there."""

from __future__ import annotations

import os
import stat

import httpx
import pytest

from tests.conftest import real_trial_path

from svc_helpers import Server, wait_until


@pytest.fixture
def server_settings(settings):
    return settings.with_overrides(job_time_limit_s=900.0)  # a real fit on a loaded machine


@pytest.fixture
def server(server_settings):
    s = Server(server_settings)
    yield s
    s.stop()


def _poll(client, path, done, timeout_s, what):
    return wait_until(
        lambda: (lambda body: body if done(body) else None)(client.get(path).json()),
        timeout_s,
        what,
        interval_s=0.2,
    )


def _wait_for_fit(client, job_id):
    job = _poll(
        client,
        f"/jobs/{job_id}",
        lambda b: b["state"] in ("succeeded", "failed"),
        900,
        "the fit job to finish",
    )
    assert job["state"] == "succeeded", job["error"]
    fit = client.get(f"/fits/{job['fit_id']}").json()
    assert fit["schema"] == "gaitlab.fit.v1" and fit["model"] == "sum"
    assert fit["provenance"]["inputs"] and fit["provenance"]["code_version"]
    assert client.get("/subjects/LAB-007/report").json()["fits"][0]["fit_id"] == job["fit_id"]


def _cancel_running_fit(client, job_id):
    _poll(client, f"/jobs/{job_id}", lambda b: b["state"] != "queued", 60, "the fit to start")
    assert client.post(f"/jobs/{job_id}/cancel").json()["cancel_requested"]
    job = _poll(
        client,
        f"/jobs/{job_id}",
        lambda b: b["state"] in ("succeeded", "failed"),
        60,
        "the cancelled fit to stop",
    )
    assert job["state"] == "succeeded" or job["error"] == "cancelled"


@pytest.mark.slow
def test_end_to_end_over_http_and_restart(server, server_settings):
    settings = server_settings
    server.start()
    token_file = settings.admin_token_path
    assert stat.S_IMODE(os.stat(token_file).st_mode) == 0o600
    assert stat.S_IMODE(os.stat(settings.data_dir).st_mode) == 0o700
    token = token_file.read_text().strip()
    headers = {"Authorization": f"Bearer {token}"}
    with httpx.Client(base_url=server.url, headers=headers, timeout=30) as client:
        assert client.get("/subjects", headers={"Authorization": ""}).status_code == 401
        assert (
            client.post("/subjects", json={"id": "LAB-007", "height_m": 1.76, "mass_kg": 74.0}).status_code
            == 201
        )
        trial_ids = {}
        for name, kind in (("PiG_Calibration3_FF.c3d", "static"), ("PiG_Motion3_FF.c3d", "walk")):
            with open(real_trial_path(name), "rb") as f:
                r = client.post(
                    "/subjects/LAB-007/trials",
                    params={"kind": kind},
                    files={"file": (name, f, "application/octet-stream")},
                )
            assert r.status_code == 201, r.text
            trial_ids[kind] = r.json()["trial_id"]
        walk = _poll(
            client,
            f"/trials/{trial_ids['walk']}",
            lambda b: b["state"] in ("processed", "failed"),
            90,
            "the walk to be processed",
        )
        assert walk["state"] == "processed", walk["error"]
        assert walk["result"]["schema"] == "gaitlab.trial.v1"
        assert walk["result"]["cycle"] is not None
        job_id = client.post("/subjects/LAB-007/fits", json={"model": "sum"}).json()["job_id"]
        if settings.url.startswith("postgresql"):
            _cancel_running_fit(client, job_id)  # the fit itself is proven on SQLite (time)
        else:
            _wait_for_fit(client, job_id)
        report = client.get("/subjects/LAB-007/report").json()
        assert {t["state"] for t in report["trials"]} == {"processed"}
        before = {
            "subject": client.get("/subjects/LAB-007").json(),
            "walk": client.get(f"/trials/{trial_ids['walk']}").json(),
            "job": client.get(f"/jobs/{job_id}").json(),
        }

    server.stop()
    server.start()  # same data dir, same database
    assert settings.admin_token_path.read_text().strip() == token  # no second admin token
    with httpx.Client(base_url=server.url, headers=headers, timeout=30) as client:
        after = {
            "subject": client.get("/subjects/LAB-007").json(),
            "walk": client.get(f"/trials/{trial_ids['walk']}").json(),
            "job": client.get(f"/jobs/{job_id}").json(),
        }
    assert after == before
    _regress_over_http(server, settings, token)


def _regress_over_http(server, settings, token):
    """`gaitlab regress --url` against the live server (POST /regressions, poll, GET); the filter
    selects no fit, so this proves the remote path without a second fit — and that a selection
    matching no stored fit fails (exit 1, a failing JUnit case), never a false green in CI."""
    import subprocess

    from svc_helpers import GAITLAB, REPO, service_env

    junit = settings.data_dir.parent / "regress.xml"
    result = subprocess.run(
        [*GAITLAB, "regress", "--url", server.url, "--model", "continuous", "--junit", str(junit)],
        env=service_env(settings, GAITLAB_TOKEN=token),
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert result.returncode == 1, result.stdout + result.stderr
    assert "0 passed, 1 failed" in result.stdout and "store a fit first" in result.stdout
    assert junit.read_text().startswith("<?xml") and "<failure" in junit.read_text()
    denied = subprocess.run(
        [*GAITLAB, "regress", "--url", server.url],
        env=service_env(settings, GAITLAB_TOKEN="glt_wrong"),
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert denied.returncode == 2 and "401" in denied.stderr


# SQLite only: uvicorn's processes and logging are the same on either engine, and SQLite is the
# harder case for two processes writing; serve on PostgreSQL is the test above's. (25 s a run.)
@pytest.mark.parametrize("database_url", ["sqlite"], indirect=True)
def test_several_api_processes_share_the_port_and_keep_the_audit_log(settings):
    """`serve --api-processes 2`: both processes answer (each with its own caches), every change
    is still audited (uvicorn applies the logging config in the processes it spawns), and SIGTERM
    stops them all."""
    server = Server(settings, workers=0, api_processes=2).start()
    try:
        # start() returns once one process answers; the second may still be importing (seen in
        # CI on a loaded machine), so wait for both to report startup before spreading requests
        wait_until(
            lambda: server.log_text().count("Application startup complete") >= 2,
            90,
            "both API processes to start",
        )
        token = (settings.data_dir / "admin-token").read_text().strip()
        headers = {"Authorization": f"Bearer {token}"}
        with httpx.Client(base_url=server.url, headers=headers, timeout=30) as client:
            codes = [f"AP-{i}" for i in range(6)]
            for code in codes:  # new connections: the kernel spreads them over the processes
                with httpx.Client(base_url=server.url, headers=headers, timeout=30) as one:
                    assert (
                        one.post("/subjects", json={"id": code, "height_m": 1.7, "mass_kg": 70}).status_code
                        == 201
                    )
            for code in codes:
                assert client.get(f"/subjects/{code}/report").json()["subject"]["id"] == code
        wait_until(
            lambda: server.log_text().count("action=subject.create") == len(codes),
            10,
            "an audit line per subject created",
        )
        pids = {
            line.split("[")[1].split("]")[0]
            for line in server.log_text().splitlines()
            if "Started server process" in line
        }
        assert len(pids) == 2, server.log_text()[-2000:]
    finally:
        server.stop()
    assert server.proc.returncode == 0, server.log_text()[-2000:]
