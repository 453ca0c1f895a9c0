"""A bounded chaos run (issue 15): real uploads of real C3D files (each processed in a real worker)
and queue jobs, while worker processes are SIGKILLed and restarted at random — and on PostgreSQL
every database connection is cut (pg_terminate_backend) now and then — then the integrity sweep.
Nothing lost (every upload a trial, every job final), nothing duplicated (one trial per file, each
job's result stored once, each trial's document once), every state final and true (trial states
agree with their jobs; check-integrity clean). The counts are printed (pytest -s) for the note.

Fits are represented by `sleep` jobs (test kind, SLEEP_S each): a real fit takes minutes on these
cores and would not keep the run bounded; the queue treats every kind alike (leases, fencing)."""

from __future__ import annotations

import json
import os
import random
import signal
import time

import pytest
import queue_kinds  # noqa: F401  (registers the test-only kinds)
from sqlalchemy import func, select

from gaitlab.app.db.models import Job, JobState, Trial, TrialState
from gaitlab.app.jobs import queue
from gaitlab.app.services import integrity
from tests.conftest import real_trial_path

from svc_helpers import PG_ADMIN_URL, auth, fast_settings, start_worker, stop, wait_until

# A kill at most every KILL_EVERY_S and only after JOBS_PER_KILL jobs have finished since the last
# one: the run kills workers however fast or loaded the machine is, and still makes progress
# (bounded). Every kill costs a worker restart (~3-5 s of imports on these cores): one kill per
# finished job (15 kills, 12-13 of them mid-job) made the run 45-65 s an engine; one per two
# finished jobs gives ~8 kills spread over the whole run, most of them mid-job, and on
# PostgreSQL a cut of every connection every CUT_EVERY kills (~4 cuts).
UPLOADS, SLEEPS, SLEEP_S, KILL_EVERY_S, JOBS_PER_KILL, CUT_EVERY, WORKERS = 5, 10, 1.5, 1.0, 2, 2, 2


def _cut_connections(database: str) -> int:
    import psycopg

    with psycopg.connect(PG_ADMIN_URL, autocommit=True) as conn:
        rows = conn.execute(
            "SELECT pg_terminate_backend(pid) FROM pg_stat_activity "
            "WHERE datname = %s AND pid <> pg_backend_pid()",
            (database,),
        ).fetchall()
    return len(rows)


def _busy_worker(db, workers, rng) -> tuple[int, int]:
    """(index, 1) of a worker that holds a running job (killed mid-job), else (any index, 0)."""
    with db.read() as session:
        owners = set(session.scalars(select(Job.worker_id).where(Job.state == JobState.running)))
    busy = [i for i, w in enumerate(workers) if any(o and o.endswith(f":{w.pid}") for o in owners)]
    return (rng.choice(busy), 1) if busy else (rng.randrange(len(workers)), 0)


def _live(db) -> int:
    with db.read() as session:
        return session.scalar(
            select(func.count()).select_from(Job).where(Job.state.in_((JobState.queued, JobState.running)))
        )


def _all_final(db) -> bool:
    return _live(db) == 0


@pytest.mark.slow
@pytest.mark.timeout(480)
def test_chaos_uploads_and_jobs_while_workers_and_connections_die(tmp_path, database_url, db):
    from fastapi.testclient import TestClient

    from gaitlab.app.api.main import create_app
    from gaitlab.app.core.security import create_token

    settings = fast_settings(tmp_path / "data", database_url, max_attempts=10, lease_s=2.0, heartbeat_s=0.3)
    with db.write() as session:
        _, secret = create_token(session, "admin")
    marks = tmp_path / "marks"
    marks.mkdir()
    rng = random.Random(15)
    data = real_trial_path("PiG_Motion3_FF.c3d").read_bytes()
    workers = [start_worker(settings, GAITLAB_MAX_ATTEMPTS="10") for _ in range(WORKERS)]
    counts = {
        "uploads": UPLOADS,
        "sleep_jobs": SLEEPS,
        "workers_killed": 0,
        "killed_mid_job": 0,
        "connection_cuts": 0,
        "connections_cut": 0,
    }
    postgres = not database_url.startswith("sqlite")
    try:
        with TestClient(create_app(settings), raise_server_exceptions=False) as client:
            client.headers.update(auth(secret))
            assert (
                client.post("/subjects", json={"id": "CHAOS", "height_m": 1.7, "mass_kg": 70}).status_code
                == 201
            )
            jobs = []
            for i in range(max(UPLOADS, SLEEPS)):
                if i < UPLOADS:
                    body = data + f"chaos-{i}".encode().ljust(512, b"\0")
                    up = client.post(
                        "/subjects/CHAOS/trials",
                        params={"kind": "walk"},
                        files={"file": (f"walk-{i}.c3d", body, "application/octet-stream")},
                    )
                    assert up.status_code == 201, up.text
                if i < SLEEPS:
                    with db.write() as session:
                        job, _ = queue.enqueue(
                            session,
                            "sleep",
                            {"seconds": SLEEP_S, "tag": f"s{i}", "marker_dir": str(marks)},
                            max_attempts=10,
                        )
                        jobs.append(job.id)
            deadline, next_kill = time.monotonic() + 420, time.monotonic() + KILL_EVERY_S
            live_at_kill = _live(db) + JOBS_PER_KILL  # the first kill once KILL_EVERY_S has passed
            while (live := _live(db)) > 0:
                assert time.monotonic() < deadline, "the run did not finish in 420 s"
                # the next kill once KILL_EVERY_S has passed AND JOBS_PER_KILL jobs have finished
                # since the last one: the run makes progress however loaded the machine is (bounded).
                if time.monotonic() >= next_kill and live <= live_at_kill - JOBS_PER_KILL:
                    live_at_kill = live
                    victim, mid_job = _busy_worker(db, workers, rng)
                    counts["killed_mid_job"] += mid_job
                    os.kill(workers[victim].pid, signal.SIGKILL)
                    workers[victim].wait(10)
                    counts["workers_killed"] += 1
                    workers[victim] = start_worker(settings, GAITLAB_MAX_ATTEMPTS="10")
                    if postgres and counts["workers_killed"] % CUT_EVERY == 0:
                        counts["connection_cuts"] += 1
                        counts["connections_cut"] += _cut_connections(database_url.rsplit("/", 1)[1])
                    next_kill = time.monotonic() + KILL_EVERY_S
                time.sleep(0.1)
            wait_until(lambda: _all_final(db), 30, "the last jobs")
            trials = client.get("/subjects/CHAOS").json()["trials"]
    finally:
        for worker in workers:
            stop(worker)
    with db.read() as session:
        rows = session.execute(select(Job.kind, Job.state, Job.attempts)).all()
        trial_rows = session.execute(select(Trial.state, Trial.result.is_not(None))).all()
    counts["jobs"] = len(rows)
    counts["succeeded"] = sum(state is JobState.succeeded for _, state, _ in rows)
    counts["failed"] = sum(state is JobState.failed for _, state, _ in rows)
    counts["attempts_total"] = sum(attempts for *_, attempts in rows)
    counts["trials_processed"] = sum(state is TrialState.processed and has for state, has in trial_rows)
    sleep_done = [n for n in os.listdir(marks) if ".done." in n]
    counts["sleep_runs_finished"] = len(sleep_done)
    report = integrity.check(settings, db)
    counts["integrity_clean"] = report.clean
    print("\nchaos counts:", json.dumps(counts))
    assert len(trials) == UPLOADS and len({t["sha256"] for t in trials}) == UPLOADS, "nothing lost or doubled"
    assert counts["jobs"] == UPLOADS + SLEEPS
    assert counts["succeeded"] == UPLOADS + SLEEPS, rows  # every job final, and true
    assert counts["trials_processed"] == UPLOADS and all(t["state"] == "processed" for t in trials)
    assert counts["workers_killed"] >= 3, "the run was long enough to kill workers"
    assert counts["attempts_total"] > counts["jobs"], "some jobs were interrupted and re-run"
    with db.read() as session:
        results = [queue.get(session, job_id).result for job_id in jobs]
    assert all(r == {"slept_s": SLEEP_S} for r in results), "each result stored once, as computed"
    assert report.clean, report.as_dict()
