"""Workers: claim jobs from the database queue and run each in a child process with a time and a
memory limit, so a native crash or a hang on a hostile file ends that child and fails that job
with a reason, and nothing else.

    run_worker(settings, worker_id)      one worker: reap expired leases, claim, run, record; loop
    drain(settings)                      the same loop, returning when no job is runnable
    run_child(kind, data, …)             one attempt in a forked child (RLIMIT_AS, PDEATHSIG,
                                         wall-clock limit), heartbeating the lease while it runs
    supervise(settings, concurrency)     N worker processes; restarts one that dies; SIGTERM →
                                         each stops claiming, finishes or releases its job, exits

SIGTERM to a worker: stop claiming; a running job gets `shutdown_grace_s` to finish, else its
child is killed and the job released (queued again, the attempt not counted).
"""
from __future__ import annotations

import ctypes
import logging
import multiprocessing as mp
import os
import resource
import signal
import socket
import time
import traceback
from dataclasses import dataclass

from gaitlab.app.jobs import queue
from gaitlab.app.core.config import Settings
from gaitlab.app.db.engine import Database
from gaitlab.app.jobs.steps import Context, JobFailure, steps_for
from gaitlab.app.core.storage import Storage
from gaitlab.pipeline.errors import GaitlabError

log = logging.getLogger("gaitlab.worker")
SHUTDOWN_GRACE_S = float(os.environ.get("GAITLAB_SHUTDOWN_GRACE_S", "10"))
PR_SET_PDEATHSIG = 1


@dataclass(frozen=True)
class Outcome:
    ok: bool
    value: dict | None = None
    reason: str = ""
    retryable: bool = True
    released: bool = False      # shutting down: give the job back


class _Stop:
    """Set by SIGTERM/SIGINT: stop claiming."""

    requested = False


def _child_main(kind_name: str, data: dict, memory_mb: int, conn) -> None:
    """Runs in the forked child: limits, compute, send ("ok", value) | ("fail", reason, retryable)."""
    try:
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        _die_with_parent()
        limit = memory_mb * 1024 * 1024
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
        value = steps_for(kind_name).compute(data, lambda fraction, *_message: conn.send(
            ("progress", float(fraction))))
        conn.send(("ok", value))
    except JobFailure as error:
        conn.send(("fail", error.reason, error.retryable))
    except GaitlabError as error:
        conn.send(("fail", str(error), False))
    except MemoryError:
        conn.send(("fail", f"the job ran out of memory (limit {memory_mb} MB, "
                           "GAITLAB_JOB_MEMORY_MB)", False))
    except BaseException as error:  # a bug: say what, keep the traceback in the worker log
        conn.send(("fail", f"internal error ({type(error).__name__}: {error})", True,
                   traceback.format_exc()))
    finally:
        conn.close()
        os._exit(0)     # no finalisers: the inherited database connections belong to the parent


def _die_with_parent() -> None:
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
    except OSError:
        pass
    if os.getppid() == 1:
        os._exit(1)


def _exit_reason(exitcode: int | None, memory_mb: int) -> str:
    if exitcode is not None and exitcode < 0:
        name = signal.Signals(-exitcode).name
        hint = " (possibly the memory limit)" if name in ("SIGKILL", "SIGSEGV") else ""
        return f"the job's process was killed by {name}{hint}: a crash inside the pipeline or a native library"
    return f"the job's process exited with code {exitcode} without a result"


def run_child(db: Database, job: queue.ClaimedJob, data: dict, settings: Settings) -> Outcome:
    """One attempt in a forked child, heartbeating the lease; kills the child on time-out,
    lost lease, cancellation, or shutdown past the grace period."""
    ctx = mp.get_context("fork")
    receive, send = ctx.Pipe(duplex=False)
    policy = steps_for(job.kind).kind.policy          # the kind's own limits, else the settings'
    settings = settings.with_overrides(job_time_limit_s=policy.time_limit(settings),
                                       job_memory_mb=policy.memory(settings))
    child = ctx.Process(target=_child_main, args=(job.kind, data, settings.job_memory_mb, send),
                        daemon=True)
    child.start()
    send.close()
    try:
        message = _watch(db, job, settings, receive)
    finally:
        if child.is_alive():
            child.kill()
        child.join(5)
        receive.close()
    if isinstance(message, Outcome):
        return message
    if message is None:
        return Outcome(False, reason=_exit_reason(child.exitcode, settings.job_memory_mb))
    if message[0] == "ok":
        return Outcome(True, value=message[1])
    if len(message) > 3:
        log.error("job %s (%s) failed with a bug:\n%s", job.id, job.kind, message[3])
    return Outcome(False, reason=message[1], retryable=message[2])


def _watch(db: Database, job: queue.ClaimedJob, settings: Settings, receive):
    """Wait for the child's final message (a tuple), None if it died without one, or an Outcome
    when the attempt must be stopped (time limit, lost lease, cancel, shutdown)."""
    started = time.monotonic()
    deadline, stop_deadline, last_beat, progress = started + settings.job_time_limit_s, None, started, None
    while True:
        if receive.poll(min(settings.heartbeat_s, 0.2)):
            try:
                item = receive.recv()
            except EOFError:
                return None                 # the child died without a word
            if item[0] != "progress":
                return item
            progress = item[1]
        now = time.monotonic()
        if now > deadline:
            return Outcome(False, reason=f"the job took longer than its time limit of "
                           f"{settings.job_time_limit_s:g} s (GAITLAB_JOB_TIME_LIMIT_S)",
                           retryable=False)
        if _Stop.requested:
            stop_deadline = stop_deadline or now + SHUTDOWN_GRACE_S
            if now > stop_deadline:
                return Outcome(False, released=True)
        if now - last_beat >= settings.heartbeat_s:
            last_beat = now
            with db.write() as session:
                beat = queue.heartbeat(session, job, settings.lease_s, progress)
            if beat is queue.Beat.lost:
                return Outcome(False, reason="lease lost", released=True)
            if beat is queue.Beat.cancel:
                return Outcome(False, reason=queue.CANCELLED, retryable=False)


def execute(db: Database, job: queue.ClaimedJob, settings: Settings, ctx: Context) -> Outcome:
    """Run one claimed job to its recorded outcome."""
    kind = steps_for(job.kind)
    if kind is None:
        outcome = Outcome(False, reason=f"unknown job kind {job.kind!r}", retryable=False)
    else:
        try:
            with db.read() as session:
                data = kind.prepare(session, job.payload, ctx)
            outcome = run_child(db, job, data, settings)
        except (JobFailure, GaitlabError) as error:
            outcome = Outcome(False, reason=getattr(error, "reason", str(error)), retryable=False)
    record(db, job, outcome, settings)
    return outcome


def record(db: Database, job: queue.ClaimedJob, outcome: Outcome, settings: Settings) -> None:
    """Store the outcome; a final failure runs the kind's handler inside queue.fail_attempt."""
    kind = steps_for(job.kind)
    if outcome.released:
        if outcome.reason != "lease lost":
            with db.write() as session:
                queue.release(session, job)
        return
    if outcome.ok:
        try:
            with db.write() as session:
                result = kind.store(session, job, outcome.value)
                if not queue.succeed(session, job, result):
                    raise _LeaseLost()
        except _LeaseLost:
            log.warning("job %s: lease lost before its result was stored; not stored", job.id)
        return
    with db.write() as session:
        queue.fail_attempt(session, job, outcome.reason, base_backoff_s=settings.backoff_s,
                           retryable=outcome.retryable)


class _LeaseLost(Exception):
    pass


def run_worker(settings: Settings, worker_id: str | None = None, *, max_jobs: int | None = None,
               install_signals: bool = True) -> int:
    """One worker's loop until SIGTERM/SIGINT (or `max_jobs` jobs). Returns jobs run."""
    worker_id = worker_id or f"{socket.gethostname()}:{os.getpid()}"
    if install_signals:
        for sig in (signal.SIGTERM, signal.SIGINT):
            signal.signal(sig, lambda *_: setattr(_Stop, "requested", True))
    _preload_pipeline()
    return _claim_and_run(settings, worker_id, max_jobs=max_jobs, until_idle=False)


def _claim_and_run(settings: Settings, worker_id: str, *, max_jobs: int | None, until_idle: bool) -> int:
    """Claim and run jobs one after another, at most `max_jobs` (None: no limit); returns jobs run.
    A worker (`until_idle` False) waits `poll_s` when none is runnable and stops on SIGTERM/SIGINT;
    drain (`until_idle` True) returns as soon as none is runnable and ignores the stop flag."""
    db, ctx = Database(settings.url), Context(settings, Storage(settings.uploads_dir))
    done = 0
    try:
        while (until_idle or not _Stop.requested) and (max_jobs is None or done < max_jobs):
            job = _next_job(db, worker_id, settings)
            if job is None:
                if until_idle:
                    break
                _sleep(settings.poll_s)
                continue
            execute(db, job, settings, ctx)
            done += 1
    finally:
        db.dispose()
    return done


def _next_job(db: Database, worker_id: str, settings: Settings) -> queue.ClaimedJob | None:
    with db.write() as session:
        queue.reap_expired(session, base_backoff_s=settings.backoff_s)
    with db.write() as session:
        return queue.claim(session, worker_id, settings.lease_s, postgres=not db.sqlite)


def _sleep(seconds: float) -> None:
    end = time.monotonic() + seconds
    while not _Stop.requested and time.monotonic() < end:
        time.sleep(min(0.05, seconds))


def _preload_pipeline() -> None:
    """Import the pipeline once in the worker so each forked child starts warm."""
    for module in ("gaitlab.pipeline.process", "gaitlab.pipeline.fit"):
        try:
            __import__(module)
        except Exception:       # absent or broken: the job says so when it runs
            pass


def supervise(settings: Settings, concurrency: int) -> int:
    """Run `concurrency` worker processes until SIGTERM/SIGINT; restart any that dies."""
    ctx = mp.get_context("spawn")
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: setattr(_Stop, "requested", True))
    host = socket.gethostname()
    procs: dict[int, mp.Process] = {}
    while not _Stop.requested:
        for slot in range(concurrency):
            proc = procs.get(slot)
            if proc is None or not proc.is_alive():
                if proc is not None:
                    log.warning("worker %d exited with %s; restarting it", slot, proc.exitcode)
                procs[slot] = ctx.Process(target=_worker_entry, args=(settings, f"{host}:w{slot}"))
                procs[slot].start()
        _sleep(0.5)
    for proc in procs.values():
        if proc.is_alive():
            os.kill(proc.pid, signal.SIGTERM)
    for proc in procs.values():
        proc.join(SHUTDOWN_GRACE_S + 5)
        if proc.is_alive():
            proc.kill()
    return 0


def _worker_entry(settings: Settings, name: str) -> None:
    try:       # a clean stop (SIGTERM) if the supervisor dies without stopping us
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
    except OSError:
        pass
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    run_worker(settings, f"{name}:{os.getpid()}")


def drain(settings: Settings, worker_id: str = "drain", *, max_jobs: int = 1000) -> int:
    """Run runnable jobs in this process until none is left (tests, one-off maintenance)."""
    return _claim_and_run(settings, worker_id, max_jobs=max_jobs, until_idle=True)
