"""Supervision and health (issue 15, item 6), on real databases and real processes:
/health reports database, disk and queue and answers 503 when one is down; the API answers 503
(database down) and 507 (disk full) problem JSON; workers wait out a database outage without
restarting; `serve` restarts a killed worker supervisor; SIGTERM to `serve` waits for its workers
to give their jobs back."""

from __future__ import annotations

import os
import signal
import time
import warnings
from datetime import timedelta

import httpx
import pytest
import queue_kinds  # noqa: F401  (registers the test-only kinds noop, sleep)
from sqlalchemy import update

from gaitlab.app.db.models import Job, JobState, WorkerBeat
from gaitlab.app.jobs import queue
from gaitlab.app.jobs.worker import restart_delay_s

from svc_helpers import (
    PG_ADMIN_URL,
    Server,
    auth,
    create_pg_database,
    drop_pg_database,
    fast_settings,
    postgres_reachable,
    start_worker,
    stop,
    wait_until,
)


def _enqueue(db, kind="noop", payload=None, waited_s=0.0) -> int:
    with db.write() as session:
        job, _ = queue.enqueue(session, kind, payload or {}, max_attempts=3)
        session.flush()
        if waited_s:
            job.run_after = queue.now_utc() - timedelta(seconds=waited_s)
        return job.id


def _job(db, job_id) -> Job:
    with db.read() as session:
        return queue.get(session, job_id)


def test_health_queue_down_when_jobs_wait_and_no_worker_is_alive(client, db):
    ok = client.get("/health", headers={"Authorization": ""})
    assert ok.status_code == 200, ok.text
    body = ok.json()
    assert body["checks"]["queue"] == {
        "status": "ok",
        "workers_alive": 0,
        "queued_runnable": 0,
        "oldest_queued_s": None,
    }
    assert body["checks"]["disk"]["status"] == "ok" and body["database"] == "ok"
    _enqueue(db, waited_s=30)
    down = client.get("/health")
    assert down.status_code == 503 and down.headers["content-type"].startswith("application/problem+json")
    queue_check = down.json()["checks"]["queue"]
    assert queue_check["status"] == "down" and queue_check["oldest_queued_s"] >= 30
    assert "no queue worker alive" in down.json()["detail"]
    assert down.json()["status"] == 503 and down.json()["health"] == "down"  # RFC 9457: an int
    with db.write() as session:  # a worker's heartbeat: alive again
        session.add(WorkerBeat(worker_id="host:w0:1", state="idle"))
    again = client.get("/health").json()
    assert again["status"] == again["health"] == "ok" and again["checks"]["queue"]["workers_alive"] == 1
    with db.write() as session:  # … until its heartbeat is stale
        session.execute(update(WorkerBeat).values(beat_at=queue.now_utc() - timedelta(minutes=5)))
    assert client.get("/health").status_code == 503


def test_disk_full_is_503_on_health_and_507_on_upload(tmp_path, database_url):
    from fastapi.testclient import TestClient

    from gaitlab.app.api.main import create_app
    from gaitlab.app.core.security import create_token
    from gaitlab.app.db.setup import open_database

    settings = fast_settings(tmp_path / "data", database_url, min_free_mb=1e12)  # a petabyte
    db = open_database(settings)
    with db.write() as session:
        _, secret = create_token(session, "admin")
    try:
        with TestClient(create_app(settings), raise_server_exceptions=False) as client:
            health = client.get("/health")
            assert health.status_code == 503 and health.json()["checks"]["disk"]["status"] == "down"
            assert "GAITLAB_MIN_FREE_MB" in health.json()["detail"]
            client.headers.update(auth(secret))
            assert (
                client.post("/subjects", json={"id": "S1", "height_m": 1.7, "mass_kg": 70}).status_code == 201
            )
            r = client.post(
                "/subjects/S1/trials",
                params={"kind": "walk"},
                files={"file": ("a.c3d", b"x" * 1000, "application/octet-stream")},
            )
            assert r.status_code == 507, r.text
            assert r.json()["type"] == "urn:gaitlab:problem:insufficient-storage"
            assert "disk is full" in r.json()["detail"]
        assert not list((settings.uploads_dir).glob(".upload-*")), "nothing half-written"
    finally:
        db.dispose()


def _pg_rename(old: str, new: str) -> None:
    import psycopg

    with psycopg.connect(PG_ADMIN_URL, autocommit=True) as conn:
        conn.execute("SELECT pg_terminate_backend(pid) FROM pg_stat_activity WHERE datname = %s", (old,))
        conn.execute(f'ALTER DATABASE "{old}" RENAME TO "{new}"')


@pytest.fixture
def pg(tmp_path):
    why = postgres_reachable()
    if why:
        pytest.skip(why)
    name, url = create_pg_database()
    yield name, url
    drop_pg_database(name)
    drop_pg_database(name + "_away")


@pytest.mark.postgres
def test_database_outage_is_503_and_workers_wait_it_out(pg, tmp_path):
    """The database disappears (renamed away, connections cut) and comes back: the API answers 503
    problem JSON meanwhile, /health says why, and a real worker process neither exits nor
    restarts; it logs the outage once and runs the next job once the database is back."""
    from fastapi.testclient import TestClient

    from gaitlab.app.api.main import create_app
    from gaitlab.app.core.security import create_token
    from gaitlab.app.db.setup import open_database

    name, url = pg
    settings = fast_settings(tmp_path / "data", url, poll_s=0.05, heartbeat_s=0.2)
    db = open_database(settings)
    with db.write() as session:
        _, secret = create_token(session, "admin")
    worker = start_worker(settings)
    try:
        wait_until(lambda: _enqueue_done(db), 30, "a first job to run")
        with TestClient(create_app(settings), raise_server_exceptions=False) as client:
            client.headers.update(auth(secret))
            _pg_rename(name, name + "_away")
            health = client.get("/health")
            assert health.status_code == 503, health.text
            assert health.json()["checks"]["database"]["status"] == "down"
            listing = client.get("/subjects")
            assert listing.status_code == 503 and listing.headers["retry-after"]
            assert "database is not reachable" in listing.json()["detail"]
            log_path = settings.data_dir.parent / f"worker-{os.getpid()}.log"
            wait_until(
                lambda: "database unavailable" in log_path.read_text(), 30, "the worker to meet the outage"
            )
            time.sleep(1.0)  # … and go on waiting it out (retries at 0.1, 0.2, 0.4 s …)
            assert worker.poll() is None, "the worker did not exit"
            _pg_rename(name + "_away", name)
            db.dispose()
            job_id = _enqueue(db)
            wait_until(
                lambda: _job(db, job_id).state is JobState.succeeded,
                40,
                "the worker to run a job after the outage",
            )
            assert client.get("/health").status_code == 200
    finally:
        stop(worker)
        db.dispose()
    log = (settings.data_dir.parent / f"worker-{os.getpid()}.log").read_text()
    assert log.count("database unavailable") == 1, log[-3000:]
    assert "back after" in log


def _enqueue_done(db) -> bool:
    job_id = _enqueue(db)
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:
        if _job(db, job_id).state is JobState.succeeded:
            return True
        time.sleep(0.05)
    return False


def test_restart_backoff_grows_and_is_capped():
    delays = [restart_delay_s(n) for n in range(10)]
    assert delays[:4] == [0.0, 0.5, 1.0, 2.0] and max(delays) == 30.0
    assert delays == sorted(delays)


def _children(pid: int) -> list[int]:
    out = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat") as stat:
                    fields = stat.read().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                out.append(int(entry))
    return out


def _holder(job) -> str:
    """The job's worker id and whether that process still exists (its state, parent, cmdline)."""
    pid = (job.worker_id or "").rpartition(":")[2]
    if not pid.isdigit():
        return f"worker_id={job.worker_id!r} (no process id in it)"
    try:
        with open(f"/proc/{pid}/stat") as stat:
            fields = stat.read().rsplit(")", 1)[1].split()
        with open(f"/proc/{pid}/cmdline", "rb") as handle:
            cmdline = handle.read().replace(b"\0", b" ").decode(errors="replace")
        alive = f"alive (state {fields[0]}, parent {fields[1]}): {cmdline[:200]}"
    except OSError:
        alive = "gone"
    return f"worker_id={job.worker_id} attempts={job.attempts} lease_expires_at={job.lease_expires_at}; pid {pid} {alive}"


def _worker_supervisor(server) -> int | None:
    for child in _children(server.proc.pid):
        try:
            with open(f"/proc/{child}/cmdline", "rb") as handle:
                cmdline = handle.read().split(b"\0")
        except OSError:
            continue
        if b"worker" in cmdline:
            return child
    return None


# SQLite only: what this proves is `serve`'s process supervision (restart, SIGTERM order), the
# same code on either engine; serve on PostgreSQL is test_e2e_server.py's, and a SIGTERMed worker
# giving its job back on PostgreSQL is test_queue_contract.py's. (28 s a run on these cores.)
@pytest.mark.slow
@pytest.mark.parametrize("database_url", ["sqlite"], indirect=True)
def test_serve_restarts_a_killed_worker_supervisor_and_waits_for_workers_on_sigterm(settings, db, tmp_path):
    # a 1 s grace, not the default 10 s: the 60 s job is given back at SIGTERM + 1 s either way
    server = Server(settings, workers=1, test_kinds=True, GAITLAB_SHUTDOWN_GRACE_S="1").start()
    try:
        first = wait_until(lambda: _worker_supervisor(server), 30, "the worker supervisor")
        wait_until(
            lambda: httpx.get(server.url + "/health").json()["checks"]["queue"]["workers_alive"] >= 1,
            60,
            "a worker heartbeat",
        )
        os.kill(first, signal.SIGKILL)
        second = wait_until(
            lambda: (pid := _worker_supervisor(server)) not in (None, first) and pid,
            30,
            "serve to restart the worker supervisor",
        )
        job_id = _enqueue(db)
        wait_until(
            lambda: _job(db, job_id).state is JobState.succeeded, 60, "the restarted workers to run a job"
        )
        marks = tmp_path / "marks"
        marks.mkdir()
        long_job = _enqueue(db, "sleep", {"seconds": 60, "marker_dir": str(marks), "tag": "long"})
        wait_until(lambda: any(".start." in n for n in os.listdir(marks)), 60, "the long job to start")
        server.proc.send_signal(signal.SIGTERM)
        assert server.proc.wait(60) == 0
        assert not os.path.exists(f"/proc/{second}"), "serve exited after its workers"
    finally:
        server.stop()
    # The job is given back by its worker. The restarted worker gets two SIGTERMs a moment apart
    # (serve's, and the parent-death signal when serve's watcher thread that started it exits);
    # its handler used to take a lock and deadlocked on the second (2-3 runs in ~15 on 18 Dec
    # 2026; test_queue_contract.py's burst test reproduces it). Should it happen again, say who
    # held the job, in the warnings summary.
    held = _job(db, long_job)
    if held.state is JobState.running:
        warnings.warn(f"the long job was still running after serve exited: {_holder(held)}", stacklevel=1)
    wait_until(lambda: _job(db, long_job).state is not JobState.running, 30, "the job to be given back")
    row = _job(db, long_job)
    assert row.state is JobState.queued and row.attempts == 0, "the job was given back"
    assert "restarting it" in server.log_text()
