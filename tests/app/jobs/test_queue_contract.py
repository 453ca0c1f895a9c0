"""The job queue's contract, one suite run on SQLite and PostgreSQL (Oban style).

Unit level: claims are exclusive, fenced by (worker, attempt), leases expire and are reaped with
backoff and an attempt limit, idempotency keys give the same live job, cancel and release work.
Process level (real `gaitlab worker` processes): 200 jobs / 3 workers run exactly once; a worker
SIGKILLed mid-job → another re-runs the job and it succeeds once; a job that crashes its child
fails with a reason after its attempts and the worker keeps serving; time and memory limits.
"""

from __future__ import annotations

import os
import signal
import time
from collections import Counter
from datetime import timedelta

import pytest
import queue_kinds  # noqa: F401  (registers the test-only kinds noop, sleep, crash, record)
from sqlalchemy import update

from gaitlab.app.db.models import Job, JobState
from gaitlab.app.jobs import queue
from gaitlab.app.jobs.worker import drain

from svc_helpers import fast_settings, start_worker, stop, wait_until


def enqueue(db, kind="noop", payload=None, **kw):
    kw.setdefault("max_attempts", 3)
    with db.write() as session:
        job, created = queue.enqueue(session, kind, payload or {}, **kw)
        return job.id, created


def claim(db, worker="w1", lease_s=30.0):
    with db.write() as session:
        return queue.claim(session, worker, lease_s, postgres=not db.sqlite)


def job_row(db, job_id) -> Job:
    with db.read() as session:
        return queue.get(session, job_id)


def test_claim_is_exclusive_and_ordered(db):
    first, _ = enqueue(db)
    second, _ = enqueue(db)
    urgent, _ = enqueue(db, priority=-1)
    claims = [claim(db, f"w{i}") for i in range(4)]
    assert [c.id for c in claims[:3]] == [urgent, first, second]
    assert claims[3] is None
    assert all(c.attempt == 1 for c in claims[:3])
    assert job_row(db, first).state is JobState.running


def test_idempotency_key_gives_the_same_live_job(db):
    a, created_a = enqueue(db, idempotency_key="k" * 64)
    b, created_b = enqueue(db, idempotency_key="k" * 64)
    assert a == b and created_a and not created_b
    job = claim(db)
    with db.write() as session:
        queue.fail_attempt(session, job, "bad input", base_backoff_s=0.0, retryable=False)
    c, created_c = enqueue(db, idempotency_key="k" * 64)  # a failed job may be asked again
    assert created_c and c != a


def test_success_is_fenced_by_worker_and_attempt(db):
    job_id, _ = enqueue(db)
    held = claim(db, "w1")
    impostor = queue.ClaimedJob(held.id, held.kind, held.payload, held.attempt, 3, "w2")
    with db.write() as session:
        assert not queue.succeed(session, impostor, {"x": 1})
        assert queue.heartbeat(session, impostor, 10.0) is queue.Beat.lost
    with db.write() as session:
        assert queue.heartbeat(session, held, 10.0, progress=0.5) is queue.Beat.ok
        assert queue.succeed(session, held, {"x": 2})
    with db.write() as session:
        assert not queue.succeed(session, held, {"x": 3})  # only once
    row = job_row(db, job_id)
    assert row.state is JobState.succeeded and row.result == {"x": 2} and row.progress == 1.0


def _expire(db, job_id):
    with db.write() as session:
        session.execute(
            update(Job)
            .where(Job.id == job_id)
            .values(lease_expires_at=queue.now_utc() - timedelta(seconds=1))
        )


def test_expired_lease_is_retried_then_failed(db):
    job_id, _ = enqueue(db, max_attempts=2)
    for attempt in (1, 2):
        held = claim(db)
        assert held.id == job_id and held.attempt == attempt
        _expire(db, job_id)
        with db.write() as session:
            assert queue.reap_expired(session, base_backoff_s=0.0) == 1
        with db.write() as session:
            assert queue.succeed(session, held, {}) is False  # the lost worker writes nothing
    row = job_row(db, job_id)
    assert row.state is JobState.failed and "lease expired" in row.error and row.attempts == 2


def test_failed_attempt_backs_off(db):
    job_id, _ = enqueue(db, max_attempts=3)
    held = claim(db)
    with db.write() as session:
        assert queue.fail_attempt(session, held, "boom", base_backoff_s=60.0) is JobState.queued
    assert claim(db) is None  # waiting out its backoff
    row = job_row(db, job_id)
    assert row.error.startswith("attempt 1 of 3") and row.run_after is not None
    assert queue.backoff_s(3, 2.0) == 8.0


def test_release_does_not_count_the_attempt(db):
    job_id, _ = enqueue(db)
    held = claim(db)
    with db.write() as session:
        assert queue.release(session, held)
    again = claim(db, "w2")
    assert again.id == job_id and again.attempt == 1


def test_cancel_queued_and_running(db):
    queued_id, _ = enqueue(db)
    running_id, _ = enqueue(db, priority=-1)
    held = claim(db)
    assert held.id == running_id
    with db.write() as session:
        assert queue.cancel(session, queued_id).state is JobState.failed
        assert queue.cancel(session, running_id).cancel_requested
        assert queue.cancel(session, 10**9) is None
    with db.write() as session:
        assert queue.heartbeat(session, held, 10.0) is queue.Beat.cancel
    assert claim(db) is None


def test_drain_runs_kinds_in_children(db, settings, tmp_path):
    ok, _ = enqueue(db, "noop", {"a": 1})
    user, _ = enqueue(db, "crash", {"how": "user"})
    unknown, _ = enqueue(db, "no-such-kind")
    assert drain(settings) == 3
    assert job_row(db, ok).result == {"echo": {"a": 1}}
    row = job_row(db, user)
    assert row.state is JobState.failed and row.attempts == 1  # bad input: not retried
    assert "user-fixable" in row.error
    assert "unknown job kind" in job_row(db, unknown).error


def test_crashing_child_fails_after_its_attempts_and_worker_goes_on(db, settings):
    crash, _ = enqueue(db, "crash", {"how": "segv"})
    after, _ = enqueue(db, "noop", {"b": 2})
    deadline = time.monotonic() + 30
    while job_row(db, crash).state is not JobState.failed and time.monotonic() < deadline:
        drain(settings)
        time.sleep(0.05)
    row = job_row(db, crash)
    assert row.state is JobState.failed and row.attempts == settings.max_attempts
    assert "SIGSEGV" in row.error
    assert job_row(db, after).state is JobState.succeeded


def _vm_size_mb() -> int:
    with open("/proc/self/status") as status:
        for line in status:
            if line.startswith("VmSize:"):
                return int(line.split()[1]) // 1024
    return 1024


def test_time_limit_kills_a_hanging_job(db, tmp_path, database_url):
    settings = fast_settings(tmp_path / "lim", database_url, job_time_limit_s=1.0)
    hang, _ = enqueue(db, "crash", {"how": "hang"})
    started = time.monotonic()
    drain(settings)
    assert time.monotonic() - started < 15
    row = job_row(db, hang)
    assert row.state is JobState.failed and "time limit" in row.error


def test_memory_limit_fails_the_job_not_the_worker(db, tmp_path, database_url):
    settings = fast_settings(tmp_path / "lim", database_url, job_memory_mb=_vm_size_mb() + 512)
    hog, _ = enqueue(db, "crash", {"how": "memory"})
    after, _ = enqueue(db, "noop")
    drain(settings)
    row = job_row(db, hog)
    assert row.state is JobState.failed and "memory" in row.error, row.error
    assert job_row(db, after).state is JobState.succeeded


# --- real worker processes --------------------------------------------------------------------


def _markers(folder, what):
    return Counter(name.split(".")[0] for name in os.listdir(folder) if f".{what}." in name)


@pytest.mark.slow
def test_200_jobs_3_workers_each_runs_exactly_once(db, settings, tmp_path):
    """`gaitlab worker --concurrency 3` (three worker processes claiming concurrently)."""
    marks = tmp_path / "marks"
    marks.mkdir()
    ids = [enqueue(db, "record", {"marker_dir": str(marks), "tag": f"j{i}"})[0] for i in range(200)]
    workers = [start_worker(settings, concurrency=3)]  # one supervisor, 3 worker processes
    try:
        wait_until(lambda: sum(_markers(marks, "run").values()) >= 200, 120, "200 jobs to run")
        wait_until(
            lambda: all(job_row(db, i).state is JobState.succeeded for i in ids[-5:]),
            20,
            "the last jobs to be recorded",
        )
    finally:
        for w in workers:
            stop(w)
    runs = _markers(marks, "run")
    assert len(runs) == 200 and set(runs.values()) == {1}, "every job exactly once"
    with db.read() as session:
        assert queue.state_counts(session) == {"succeeded": 200}
    with db.read() as session:
        owners = {j.worker_id for j in session.query(Job)}
    assert len(owners) >= 2, "the work was shared between workers"
    assert workers[0].returncode == 0, "SIGTERM stops the supervisor and its workers cleanly"


@pytest.mark.slow
def test_worker_killed_mid_job_is_rerun_by_another_and_succeeds_once(db, settings, tmp_path):
    marks = tmp_path / "marks"
    marks.mkdir()
    job_id, _ = enqueue(db, "sleep", {"seconds": 1.5, "marker_dir": str(marks), "tag": "slow"})
    first = start_worker(settings)
    second = None
    try:
        wait_until(lambda: _markers(marks, "start")["slow"] == 1, 30, "the job to start")
        os.kill(first.pid, signal.SIGKILL)
        first.wait(10)
        second = start_worker(settings)
        wait_until(lambda: job_row(db, job_id).state is JobState.succeeded, 60, "the re-run")
    finally:
        stop(first)
        if second is not None:
            stop(second)
    assert _markers(marks, "start")["slow"] == 2  # started twice …
    assert _markers(marks, "done")["slow"] == 1  # … finished once
    row = job_row(db, job_id)
    assert row.attempts == 2 and row.state is JobState.succeeded


def _worker_running_a_long_job(db, settings, tmp_path):
    """(job id, worker process) once the worker has started a 30 s job (short shutdown grace)."""
    marks = tmp_path / "marks"
    marks.mkdir()
    job_id, _ = enqueue(db, "sleep", {"seconds": 30, "marker_dir": str(marks), "tag": "long"})
    worker = start_worker(settings, GAITLAB_SHUTDOWN_GRACE_S="0.5")
    try:
        wait_until(lambda: _markers(marks, "start")["long"] == 1, 30, "the job to start")
    except BaseException:
        stop(worker)
        raise
    return job_id, worker


@pytest.mark.slow
def test_a_burst_of_sigterms_still_releases_the_running_job(db, settings, tmp_path):
    """`serve` stopping a restarted worker sends it two SIGTERMs a moment apart (its own, and the
    kernel's parent-death signal when the thread that started the worker exits). A handler that
    takes a lock (threading.Event.set) deadlocks when the second signal lands inside the first
    handler: the worker then hung until killed and its job stayed `running` (seen in CI,
    18 Dec 2026). A burst of signals makes that landing near-certain."""
    job_id, worker = _worker_running_a_long_job(db, settings, tmp_path)
    try:
        for _ in range(2000):
            if worker.poll() is not None:
                break
            os.kill(worker.pid, signal.SIGTERM)
        assert worker.wait(20) == 0
    finally:
        stop(worker)
    row = job_row(db, job_id)
    assert row.state is JobState.queued and row.attempts == 0


@pytest.mark.slow
def test_sigterm_releases_the_running_job(db, settings, tmp_path):
    job_id, worker = _worker_running_a_long_job(db, settings, tmp_path)
    try:
        worker.terminate()
        assert worker.wait(20) == 0
    finally:
        stop(worker)
    row = job_row(db, job_id)
    assert row.state is JobState.queued and row.attempts == 0
