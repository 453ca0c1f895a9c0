"""The durable job queue: every SQL statement that touches `jobs` is here.

States: queued → running → succeeded | failed (a cancelled job is failed with `error` saying so).

    enqueue    a new job, or the live one with the same idempotency key; a job has an owner (the
               token that asked for it) and a kind's quota caps the owner's live jobs of that kind

    claim      one atomic statement: PostgreSQL `UPDATE … WHERE id = (SELECT … FOR UPDATE SKIP
               LOCKED) RETURNING`, SQLite the same conditional `UPDATE … RETURNING` under the
               database's single write lock. The claim increments `attempts` and sets a lease.
    heartbeat  renews the lease while the job runs; tells the worker when it lost the job (its
               lease expired and it was taken again) or when a cancel was asked for.
    reap       a running job whose lease expired (its worker died) goes back to queued with backoff,
               or to failed when it has used its attempts.
    finish     succeed / fail_attempt / release are fenced by (worker_id, attempts): a worker that
               lost its lease can no longer write its outcome, so a job's result is stored once.

Final states in one place: every way a job can end failed — its last attempt failing
(`fail_attempt`), a cancel of a queued job (`cancel`; a running one fails through `fail_attempt`
once its worker stops it), a lease that expires on the last attempt (`reap_expired`) — calls the
kind's failure handler (`on_final_failure`, registered by gaitlab.app.jobs.kinds) in the same
transaction; success stores the kind's result in the worker's transaction with `succeed`. Text
that is stored (errors, results) goes through `safe_json` (valid UTF-8, no control characters).

Times are UTC from the workers' clocks (keep the machines on NTP when workers run on several).
"""

from __future__ import annotations

import enum
import logging
from collections.abc import Callable
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta
from typing import Any

from sqlalchemy import ColumnElement, and_, case, func, select, update
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from gaitlab.app.core.errors import Forbidden, TooManyRequests
from gaitlab.app.core.text import safe_json, safe_text
from gaitlab.app.db.models import Job, JobState

CANCELLED = "cancelled"
LEASE_LOST = "the worker running it stopped responding (lease expired)"
log = logging.getLogger("gaitlab.queue")


class QuotaExceeded(TooManyRequests):
    """The caller has as many live jobs of this kind as its quota allows (HTTP 429)."""


class NotYourJob(Forbidden):
    """Only the token that asked for a job (or an admin) may cancel it (HTTP 403)."""


def now_utc() -> datetime:
    return datetime.now(UTC)


@dataclass(frozen=True)
class ClaimedJob:
    """A job a worker holds: the fencing token is (worker_id, attempt)."""

    id: int
    kind: str
    payload: dict[str, Any]
    attempt: int
    max_attempts: int
    worker_id: str


class Beat(str, enum.Enum):
    ok = "ok"
    lost = "lost"  # the lease is gone: stop the job, write nothing
    cancel = "cancel"  # a cancel was asked for: stop the job, mark it failed


def backoff_s(attempt: int, base_s: float) -> float:
    """Wait before retry number `attempt` (1-based): base · 2^(attempt−1), capped at 1 h."""
    return min(base_s * 2 ** max(attempt - 1, 0), 3600.0)


def enqueue(
    session: Session,
    kind: str,
    payload: dict[str, Any],
    *,
    max_attempts: int,
    idempotency_key: str | None = None,
    priority: int = 0,
    owner_token_id: int | None = None,
    quota: int | None = None,
) -> tuple[Job, bool]:
    """Add a job, or return the live (not failed) job with the same idempotency key.
    Returns (job, created). With an owner and a quota, QuotaExceeded when the owner already has
    `quota` queued or running jobs of this kind (asking again for a live job never counts).
    Call it through a kind (`gaitlab.app.jobs.kinds`: `PROCESS_TRIAL.enqueue(session, payload)`)."""
    if idempotency_key:
        existing = live_job_for_key(session, idempotency_key)
        if existing is not None:
            return existing, False
    if owner_token_id is not None and quota is not None:
        _check_quota(session, kind, owner_token_id, quota)
    job = Job(
        kind=kind,
        payload=payload,
        idempotency_key=idempotency_key,
        priority=priority,
        max_attempts=max_attempts,
        state=JobState.queued,
        attempts=0,
        run_after=now_utc(),
        cancel_requested=False,
        owner_token_id=owner_token_id,
    )
    try:
        with session.begin_nested():
            session.add(job)
    except IntegrityError:  # a concurrent enqueue of the same key won the race
        existing = live_job_for_key(session, idempotency_key) if idempotency_key else None
        if existing is None:
            raise
        return existing, False
    return job, True


def _check_quota(session: Session, kind: str, owner_token_id: int, quota: int) -> None:
    """Exact under concurrency: SQLite's writers hold the one write lock (BEGIN IMMEDIATE);
    PostgreSQL's take a transaction-scoped advisory lock on the owner first."""
    if not _is_sqlite(session):
        session.execute(select(func.pg_advisory_xact_lock(owner_token_id)))
    live = session.execute(
        select(func.count())
        .select_from(Job)
        .where(
            Job.owner_token_id == owner_token_id,
            Job.kind == kind,
            Job.state.in_((JobState.queued, JobState.running)),
        )
    ).scalar_one()
    if live >= quota:
        raise QuotaExceeded(
            f"you have {live} {kind} jobs queued or running, the most one token "
            f"may have (quota {quota}); wait for some to finish or cancel one "
            "(POST /jobs/{id}/cancel)"
        )


def live_job_for_key(session: Session, key: str) -> Job | None:
    return session.scalar(select(Job).where(Job.idempotency_key == key, Job.state != JobState.failed))


def claim(
    session: Session, worker_id: str, lease_s: float, *, postgres: bool, kinds: tuple[str, ...] | None = None
) -> ClaimedJob | None:
    """Take the next runnable job (lowest priority value, then oldest), or None."""
    now = now_utc()
    pick = (
        select(Job.id)
        .where(Job.state == JobState.queued, Job.run_after <= now, Job.cancel_requested.is_(False))
        .order_by(Job.priority, Job.id)
        .limit(1)
    )
    if kinds:
        pick = pick.where(Job.kind.in_(kinds))
    if postgres:
        pick = pick.with_for_update(skip_locked=True)
    statement = (
        update(Job)
        .where(Job.id == pick.scalar_subquery(), Job.state == JobState.queued)
        .values(
            state=JobState.running,
            attempts=Job.attempts + 1,
            worker_id=worker_id,
            lease_expires_at=now + timedelta(seconds=lease_s),
            started_at=now,
            error=None,
        )
        .returning(Job.id, Job.kind, Job.payload, Job.attempts, Job.max_attempts)
    )
    row = session.execute(statement).first()
    if row is None:
        return None
    return ClaimedJob(row.id, row.kind, row.payload, row.attempts, row.max_attempts, worker_id)


def _held(job: ClaimedJob) -> ColumnElement[bool]:
    return and_(
        Job.id == job.id,
        Job.worker_id == job.worker_id,
        Job.attempts == job.attempt,
        Job.state == JobState.running,
    )


def heartbeat(session: Session, job: ClaimedJob, lease_s: float, progress: float | None = None) -> Beat:
    """Renew the lease (and store progress in [0, 1]); say whether to go on."""
    values: dict[str, object] = {"lease_expires_at": now_utc() + timedelta(seconds=lease_s)}
    if progress is not None:
        values["progress"] = max(0.0, min(1.0, float(progress)))
    row = session.execute(
        update(Job).where(_held(job)).values(**values).returning(Job.cancel_requested)
    ).first()
    if row is None:
        return Beat.lost
    return Beat.cancel if row.cancel_requested else Beat.ok


def succeed(session: Session, job: ClaimedJob, result: dict[str, Any] | None) -> bool:
    """Mark the job succeeded; False when the worker no longer holds it (write nothing else then)."""
    row = session.execute(
        update(Job)
        .where(_held(job))
        .values(
            state=JobState.succeeded,
            result=safe_json(result),
            progress=1.0,
            finished_at=now_utc(),
            lease_expires_at=None,
            error=None,
        )
        .returning(Job.id)
    ).first()
    return row is not None


def fail_attempt(
    session: Session, job: ClaimedJob, reason: str, *, base_backoff_s: float, retryable: bool = True
) -> JobState | None:
    """Record a failed attempt: queued again after a backoff while attempts remain (and the
    failure is retryable), else failed with `reason` and the kind's failure handler run. None when
    the worker no longer holds it."""
    final = not retryable or job.attempt >= job.max_attempts
    reason = safe_text(reason)
    now = now_utc()
    values: dict[str, object] = {
        "error": f"attempt {job.attempt} of {job.max_attempts}: {reason}" if not final else reason,
        "lease_expires_at": None,
    }
    if final:
        values.update(state=JobState.failed, finished_at=now)
    else:
        values.update(
            state=JobState.queued,
            worker_id=None,
            run_after=now + timedelta(seconds=backoff_s(job.attempt, base_backoff_s)),
        )
    row = session.execute(update(Job).where(_held(job)).values(**values).returning(Job.id)).first()
    if row is None:
        return None
    if final:
        _finally_failed(session, job, reason)
    return JobState.failed if final else JobState.queued


def release(session: Session, job: ClaimedJob) -> bool:
    """Give a job back untouched (worker shutting down): queued now, this attempt not counted."""
    row = session.execute(
        update(Job)
        .where(_held(job))
        .values(
            state=JobState.queued,
            attempts=Job.attempts - 1,
            worker_id=None,
            lease_expires_at=None,
            run_after=now_utc(),
            started_at=None,
        )
        .returning(Job.id)
    ).first()
    return row is not None


def reap_expired(session: Session, *, base_backoff_s: float) -> int:
    """Jobs whose worker stopped heartbeating: retry (with backoff) or fail (running the kind's
    failure handler). Returns how many."""
    now = now_utc()
    expired = and_(Job.state == JobState.running, Job.lease_expires_at < now)
    used_up = Job.attempts >= Job.max_attempts
    rows = session.execute(
        update(Job)
        .where(expired)
        .values(
            state=case((used_up, JobState.failed.value), else_=JobState.queued.value),
            error=LEASE_LOST,
            finished_at=case((used_up, now), else_=None),
            worker_id=None,
            lease_expires_at=None,
            run_after=now + timedelta(seconds=base_backoff_s),
        )
        .returning(Job.id, Job.kind, Job.payload, Job.attempts, Job.max_attempts, Job.state)
        .execution_options(synchronize_session=False)
    ).all()
    for row in rows:
        if JobState(row.state) is JobState.failed:
            _finally_failed(
                session,
                ClaimedJob(row.id, row.kind, row.payload, row.attempts, row.max_attempts, ""),
                LEASE_LOST,
            )
    return len(rows)


def cancel(session: Session, job_id: int, *, by_token_id: int | None = None) -> Job | None:
    """Cancel: a queued job fails at once (its kind's failure handler runs); a running one is
    asked to stop (its worker kills the job's process at the next heartbeat and fails it).
    Finished jobs are left as they are. `by_token_id`: the caller's token, which must be the
    job's owner (NotYourJob otherwise); None for an admin or the operator's command line."""
    job = session.get(Job, job_id, with_for_update=not _is_sqlite(session))
    if job is None:
        return None
    if by_token_id is not None and job.owner_token_id != by_token_id:
        raise NotYourJob(
            f"job {job_id} was asked for by another token; only that token or an admin may cancel it"
        )
    if job.state == JobState.queued:
        job.state, job.error, job.finished_at = JobState.failed, CANCELLED, now_utc()
        job.cancel_requested = True
        session.flush()
        _finally_failed(
            session, ClaimedJob(job.id, job.kind, job.payload, job.attempts, job.max_attempts, ""), CANCELLED
        )
    elif job.state == JobState.running:
        job.cancel_requested = True
    session.flush()
    return job


FinalFailure = Callable[[Session, ClaimedJob, str], None]
_final_failure: dict[str, FinalFailure] = {}


def on_final_failure(kind: str, handler: FinalFailure) -> None:
    """Register what a kind does when one of its jobs has finally failed (kinds.register)."""
    _final_failure[kind] = handler


def _finally_failed(session: Session, job: ClaimedJob, reason: str) -> None:
    handler = _final_failure.get(job.kind)
    if handler is not None:
        handler(session, job, reason)


def _is_sqlite(session: Session) -> bool:
    return session.get_bind().dialect.name == "sqlite"


def get(session: Session, job_id: int) -> Job | None:
    return session.get(Job, job_id)


def state_counts(session: Session) -> dict[str, int]:
    rows = session.execute(select(Job.state, func.count()).group_by(Job.state)).all()
    return {state.value if hasattr(state, "value") else str(state): n for state, n in rows}
