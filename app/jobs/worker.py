"""Workers: claim jobs from the database queue and run each in a child process with a time and a
memory limit, so a native crash or a hang on a hostile file ends that child and fails that job
with a reason, and nothing else.

    Worker(settings, worker_id)          one worker: its settings and its stop state
      .run()                             reap expired leases, claim, run, record; loop until stopped
      .drain(max_jobs)                   the same loop, returning when no job is runnable
      .request_stop()                    (SIGTERM/SIGINT) stop claiming; release or finish the job
      .run_child(job, data)              one attempt in a child (gaitlab.pipeline.isolation:
                                         memory and time limits, PDEATHSIG), heartbeating the
                                         lease while it runs
    supervise(settings, concurrency)     N worker processes; restarts one that dies, with backoff;
                                         SIGTERM → each stops claiming, finishes or releases its job

Outages: a worker that cannot reach the database, or finds its disk full (free space under
`min_free_mb`, or ENOSPC), does not crash: it waits (poll_s · 2^n, at most OUTAGE_BACKOFF_MAX_S),
logs the reason once per outage and carries on when the database or the disk is back. A worker
records a heartbeat row (table `workers`) so that GET /health can tell live workers from dead ones.

SIGTERM to a worker: stop claiming; a running job gets `shutdown_grace_s` to finish, else its
child is killed and the job released (queued again, the attempt not counted).
"""

from __future__ import annotations

import errno
import logging
import multiprocessing as mp
import os
import signal
import socket
import time
from dataclasses import dataclass
from multiprocessing.process import BaseProcess
from typing import Any

from sqlalchemy import delete
from sqlalchemy.orm import Session

from gaitlab.app.core.config import Settings
from gaitlab.app.core.security import scrub_paths
from gaitlab.app.core.storage import storage_for
from gaitlab.app.db.engine import Database
from gaitlab.app.db.models import WorkerBeat, utcnow
from gaitlab.app.jobs import queue
from gaitlab.app.jobs.outage import disk_free_ok, is_outage
from gaitlab.app.jobs.steps import (  # and so the pipeline: children fork warm
    Context,
    JobFailure,
    Steps,
    steps_for,
)
from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.isolation import IsolatedFailure, die_with_parent, run_isolated

log = logging.getLogger("gaitlab.worker")
STOP_POLL_S = 0.1  # how soon a sleeping worker or supervisor notices a stop request
SHUTDOWN_GRACE_S = float(os.environ.get("GAITLAB_SHUTDOWN_GRACE_S", "10"))
OUTAGE_BACKOFF_MAX_S = 30.0


@dataclass(frozen=True)
class Outcome:
    ok: bool
    value: Any = None  # an ok attempt's: what the kind's compute returned in the child (a dict)
    reason: str = ""
    retryable: bool = True
    released: bool = False  # shutting down: give the job back


def _isolated_failure(failure: IsolatedFailure, settings: Settings) -> Outcome:
    """The attempt's outcome when its child gave no result."""
    if failure.kind == "timeout":
        return Outcome(
            False,
            reason=f"the job took longer than its time limit of "
            f"{settings.job_time_limit_s:g} s (GAITLAB_JOB_TIME_LIMIT_S)",
            retryable=False,
        )
    if failure.kind == "memory":
        return Outcome(
            False,
            reason=f"the job ran out of memory (limit {settings.job_memory_mb} MB, GAITLAB_JOB_MEMORY_MB)",
            retryable=False,
        )
    if failure.kind == "crash":
        name = failure.signal_name
        hint = " (possibly the memory limit)" if name in ("SIGKILL", "SIGSEGV") else ""
        what = f"killed by {name}{hint}" if name else str(failure)
        return Outcome(
            False, reason=f"the job's process was {what}: a crash inside the pipeline or a native library"
        )
    log.error("job failed with a bug:\n%s", failure.traceback)
    return Outcome(False, reason=f"internal error ({failure})")


class _Stopped(Exception):
    """Raised by the watch to end an attempt early (time limit aside): carries its outcome."""

    def __init__(self, outcome: Outcome):
        super().__init__(outcome.reason)
        self.outcome = outcome


class _LeaseLost(Exception):
    pass


class _Watch:
    """Polled by run_isolated while a job's child runs: renews the lease (with the progress),
    and stops the attempt on a lost lease, a cancel, or a shutdown past the grace period."""

    def __init__(self, worker: Worker, job: queue.ClaimedJob):
        self.worker, self.job = worker, job
        self.last_beat = time.monotonic()
        self.stop_deadline: float | None = None
        self.fraction: float | None = None

    def progress(self, fraction: float) -> None:
        self.fraction = fraction

    def __call__(self) -> None:
        worker, now = self.worker, time.monotonic()
        if worker.stopping:
            self.stop_deadline = self.stop_deadline or now + SHUTDOWN_GRACE_S
            if now > self.stop_deadline:
                raise _Stopped(Outcome(False, released=True))
        if now - self.last_beat < worker.settings.heartbeat_s:
            return
        self.last_beat = now
        with worker.db.write() as session:
            beat = queue.heartbeat(session, self.job, worker.settings.lease_s, self.fraction)
            worker.beat_in(session, f"running job {self.job.id}")
        if beat is queue.Beat.lost:
            raise _Stopped(Outcome(False, reason="lease lost", released=True))
        if beat is queue.Beat.cancel:
            raise _Stopped(Outcome(False, reason=queue.CANCELLED, retryable=False))


class _StopFlag:
    """A stop request a signal handler may set (no lock), and a sleep that notices it."""

    def __init__(self) -> None:
        self.requested = False

    def set(self, *_signal_args: object) -> None:
        self.requested = True

    def is_set(self) -> bool:
        return self.requested

    def wait(self, seconds: float) -> None:
        """Sleep up to `seconds`, waking within STOP_POLL_S of a stop request."""
        deadline = time.monotonic() + seconds
        while not self.requested and (left := deadline - time.monotonic()) > 0:
            time.sleep(min(left, STOP_POLL_S))


class Worker:
    """One queue worker: its settings, its id, its database, and whether it was asked to stop."""

    def __init__(self, settings: Settings, worker_id: str | None = None):
        self.settings = settings
        self.worker_id = worker_id or f"{socket.gethostname()}:{os.getpid()}"
        self._stop = _StopFlag()  # set by the signal handler (request_stop)
        self._last_beat = 0.0
        self._outages = 0  # consecutive outage waits (database or disk)
        self._db: Database | None = None  # while the loop runs (run / drain)
        self._ctx: Context | None = None

    @property
    def db(self) -> Database:
        if self._db is None:
            raise RuntimeError("the worker's database is open only while it runs (run / drain)")
        return self._db

    @property
    def ctx(self) -> Context:
        if self._ctx is None:
            raise RuntimeError("the worker's context exists only while it runs (run / drain)")
        return self._ctx

    # --- stop state ---------------------------------------------------------------------------
    @property
    def stopping(self) -> bool:
        return self._stop.is_set()

    def request_stop(self, *_signal_args: object) -> None:
        """Stop claiming (the SIGTERM/SIGINT handler). Only a flag is set: a handler that takes a
        lock (threading.Event.set) deadlocks when a second signal lands while the first handler
        holds it — `serve` stopping a restarted worker sends two SIGTERMs a moment apart."""
        self._stop.set()

    def install_signals(self) -> None:
        for sig in (signal.SIGTERM, signal.SIGINT):
            signal.signal(sig, self.request_stop)

    def sleep(self, seconds: float) -> None:
        self._stop.wait(seconds)

    # --- the loop -----------------------------------------------------------------------------
    def run(self, *, max_jobs: int | None = None) -> int:
        """Claim and run jobs until stopped (or `max_jobs` jobs). Returns jobs run."""
        return self._loop(max_jobs=max_jobs, until_idle=False)

    def drain(self, *, max_jobs: int = 1000) -> int:
        """Run runnable jobs until none is left (tests, one-off maintenance); ignores the stop flag."""
        return self._loop(max_jobs=max_jobs, until_idle=True)

    def _loop(self, *, max_jobs: int | None, until_idle: bool) -> int:
        self._db = Database(self.settings.url)
        self._ctx = Context(self.settings, storage_for(self.settings))
        done = 0
        try:
            while (until_idle or not self.stopping) and (max_jobs is None or done < max_jobs):
                step = self._step()
                if step is None:  # nothing runnable (or an outage wait)
                    if until_idle:
                        break
                    continue
                done += 1
        finally:
            self._forget_beat()
            self.db.dispose()
        return done

    def _step(self) -> Outcome | None:
        """One turn: claim and run a job, or wait. Outages wait with backoff instead of raising."""
        try:
            self.beat("idle")
            if not disk_free_ok(self.settings)[0]:
                raise OSError(
                    errno.ENOSPC, f"less than {self.settings.min_free_mb:g} MB free (GAITLAB_MIN_FREE_MB)"
                )
            job = self._next_job()
            if job is None:
                self._recovered()
                self.sleep(self.settings.poll_s)
                return None
            outcome = self.execute(job)
            self._recovered()
            return outcome
        except Exception as error:
            what = is_outage(error)
            if what is None:
                raise
            self._wait_out(what, error)
            return None

    def _wait_out(self, what: str, error: BaseException) -> None:
        delay = min(OUTAGE_BACKOFF_MAX_S, self.settings.poll_s * 2 ** (self._outages + 1))
        if self._outages == 0:
            log.error(
                "worker %s: %s unavailable (%s); waiting and retrying with backoff",
                self.worker_id,
                what,
                str(error).splitlines()[0][:300],
            )
        self._outages += 1
        if what == "disk":
            try:
                self.beat("backoff: disk full", force=True)
            except Exception as beat_error:
                if is_outage(beat_error) is None:
                    raise
        self.sleep(delay)

    def _recovered(self) -> None:
        if self._outages:
            log.warning("worker %s: back after %d outage waits", self.worker_id, self._outages)
            self._outages = 0

    def _next_job(self) -> queue.ClaimedJob | None:
        with self.db.write() as session:
            queue.reap_expired(session, base_backoff_s=self.settings.backoff_s)
        with self.db.write() as session:
            return queue.claim(session, self.worker_id, self.settings.lease_s, postgres=not self.db.sqlite)

    # --- heartbeat row (for /health) ----------------------------------------------------------
    def beat(self, state: str, *, force: bool = False) -> None:
        """Renew this worker's row in `workers` (at most every heartbeat_s unless forced)."""
        now = time.monotonic()
        if not force and now - self._last_beat < self.settings.heartbeat_s:
            return
        with self.db.write() as session:
            self.beat_in(session, state)
        self._last_beat = now

    def beat_in(self, session: Session, state: str) -> None:
        row = session.get(WorkerBeat, self.worker_id)
        if row is None:
            session.add(WorkerBeat(worker_id=self.worker_id, state=state[:32]))
        else:
            row.beat_at, row.state = utcnow(), state[:32]

    def _forget_beat(self) -> None:
        try:
            with self.db.write() as session:
                session.execute(delete(WorkerBeat).where(WorkerBeat.worker_id == self.worker_id))
        except Exception as error:  # the database is down as we stop: the row goes stale
            if is_outage(error) is None:
                raise

    # --- one job ------------------------------------------------------------------------------
    def execute(self, job: queue.ClaimedJob) -> Outcome:
        """Run one claimed job to its recorded outcome."""
        steps = steps_for(job.kind)
        if steps is None:
            outcome = Outcome(False, reason=f"unknown job kind {job.kind!r}", retryable=False)
        else:
            try:
                with self.db.read() as session:
                    data = steps.prepare(session, job.payload, self.ctx)
                outcome = self.run_child(job, steps, data)
            except (JobFailure, GaitlabError) as error:
                outcome = Outcome(False, reason=getattr(error, "reason", str(error)), retryable=False)
            if outcome.ok:
                outcome = self.store(job, steps, outcome)
        self.record(job, outcome)
        return outcome

    def run_child(self, job: queue.ClaimedJob, steps: Steps, data: dict[str, Any]) -> Outcome:
        """One attempt in an isolated child (gaitlab.pipeline.isolation.run_isolated: memory and
        time limits, death with the worker), heartbeating the lease meanwhile; the child is killed
        on a lost lease, a cancel, or a shutdown past the grace period."""
        policy = steps.kind.policy  # the kind's own limits, else the settings'
        time_limit_s, memory_mb = policy.time_limit(self.settings), policy.memory(self.settings)
        watch = _Watch(self, job)
        try:
            value = run_isolated(
                lambda arg, progress: steps.compute(arg, lambda f, *_: progress(f)),
                data,
                timeout_s=time_limit_s,
                memory_bytes=memory_mb * 1024 * 1024,
                passthrough=(JobFailure, GaitlabError),
                on_progress=watch.progress,
                watch=watch,
                poll_s=min(self.settings.heartbeat_s, 0.2),
                quiet=False,
            )
        except _Stopped as stopped:
            return stopped.outcome
        except JobFailure as error:
            return Outcome(False, reason=error.reason, retryable=error.retryable)
        except GaitlabError as error:
            return Outcome(False, reason=str(error), retryable=False)
        except IsolatedFailure as failure:
            return _isolated_failure(
                failure, self.settings.with_overrides(job_time_limit_s=time_limit_s, job_memory_mb=memory_mb)
            )
        return Outcome(True, value=value)

    def store(self, job: queue.ClaimedJob, steps: Steps, done: Outcome) -> Outcome:
        """Store an ok attempt's value with the job's success, in one transaction. A JobFailure of
        the kind's store (what the job is about was deleted while it ran) is the attempt's outcome
        instead; a lost lease stores nothing."""
        try:
            with self.db.write() as session:
                result = steps.store(session, job, done.value)
                if not queue.succeed(session, job, result):
                    raise _LeaseLost()
        except _LeaseLost:
            log.warning("job %s: lease lost before its result was stored; not stored", job.id)
            return Outcome(False, reason="lease lost", released=True)
        except JobFailure as error:
            return Outcome(False, reason=error.reason, retryable=error.retryable)
        return done

    def record(self, job: queue.ClaimedJob, outcome: Outcome) -> None:
        """Record an attempt that did not succeed (a success is stored by `store`); a final
        failure runs the kind's handler inside queue.fail_attempt."""
        if outcome.ok:
            return
        if outcome.released:
            if outcome.reason != "lease lost":
                with self.db.write() as session:
                    queue.release(session, job)
            return
        reason = scrub_paths(outcome.reason)
        with self.db.write() as session:
            queue.fail_attempt(
                session, job, reason, base_backoff_s=self.settings.backoff_s, retryable=outcome.retryable
            )


def run_worker(
    settings: Settings,
    worker_id: str | None = None,
    *,
    max_jobs: int | None = None,
    install_signals: bool = True,
) -> int:
    """One worker's loop until SIGTERM/SIGINT (or `max_jobs` jobs). Returns jobs run."""
    worker = Worker(settings, worker_id)
    if install_signals:
        worker.install_signals()
    return worker.run(max_jobs=max_jobs)


def drain(settings: Settings, worker_id: str = "drain", *, max_jobs: int = 1000) -> int:
    """Run runnable jobs in this process until none is left (tests, one-off maintenance)."""
    return Worker(settings, worker_id).drain(max_jobs=max_jobs)


def restart_delay_s(failures: int) -> float:
    """Wait before restarting a process that died `failures` times in a row: 0.5 · 2^(n−1), ≤ 30 s."""
    return 0.0 if failures <= 0 else min(OUTAGE_BACKOFF_MAX_S, 0.5 * 2 ** (failures - 1))


HEALTHY_RUN_S = 60.0  # a process that lived this long resets its restart backoff


@dataclass
class _Slot:
    proc: BaseProcess | None = None
    started: float = 0.0
    failures: int = 0
    restart_at: float = 0.0


def supervise(settings: Settings, concurrency: int) -> int:
    """Run `concurrency` worker processes until SIGTERM/SIGINT; restart any that dies, waiting
    longer after each quick death (restart_delay_s), so a broken deployment does not spin.
    The signal handler only sets a flag (see Worker.request_stop for why no lock)."""
    stop = _StopFlag()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, stop.set)
    ctx, host = mp.get_context("spawn"), socket.gethostname()
    slots = [_Slot() for _ in range(concurrency)]
    while not stop.is_set():
        now = time.monotonic()
        for number, slot in enumerate(slots):
            if slot.proc is not None and not slot.proc.is_alive():
                lived = now - slot.started
                slot.failures = 0 if lived >= HEALTHY_RUN_S else slot.failures + 1
                slot.restart_at = now + restart_delay_s(slot.failures)
                log.warning(
                    "worker %d exited with %s after %.1f s; restarting it in %.1f s",
                    number,
                    slot.proc.exitcode,
                    lived,
                    slot.restart_at - now,
                )
                slot.proc = None
            if slot.proc is None and now >= slot.restart_at:
                slot.proc = ctx.Process(target=_worker_entry, args=(settings, f"{host}:w{number}"))
                slot.proc.start()
                slot.started = now
        stop.wait(0.2)
    _stop_all([slot.proc for slot in slots if slot.proc is not None])
    return 0


def _stop_all(procs: list[BaseProcess]) -> None:
    for proc in procs:
        if proc.is_alive():
            proc.terminate()  # SIGTERM
    for proc in procs:
        proc.join(SHUTDOWN_GRACE_S + 5)
        if proc.is_alive():
            proc.kill()


def _worker_entry(settings: Settings, name: str) -> None:
    die_with_parent(signal.SIGTERM)  # a clean stop if the supervisor dies without stopping us
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    run_worker(settings, f"{name}:{os.getpid()}")
