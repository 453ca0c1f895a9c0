"""SQLAlchemy 2 ORM models: everything the service stores except the uploaded files themselves.

Tables: subjects, visits (a subject's sessions in the lab: date, label, notes), trials (one per
distinct uploaded file, each in one visit), jobs (the queue), fits, reports, regressions, tokens,
deletions (what an admin deleted: by whom, when, and the deleted trials' file hashes),
web_sessions (the pages' server-side sessions), workers (each queue worker's heartbeat, for
/health). Invariants live in the schema: a file's sha256 is unique across trials, and a
job's idempotency key is unique among jobs that have not failed (a partial unique index), so asking
for the same work twice gives the same job while a failed job may be asked for again.
"""

from __future__ import annotations

import enum
from datetime import UTC, date, datetime
from typing import Any

from sqlalchemy import (
    JSON,
    BigInteger,
    Boolean,
    Date,
    DateTime,
    Enum,
    Float,
    ForeignKey,
    Index,
    Integer,
    String,
    Text,
    text,
)
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column

# SQLite only auto-increments INTEGER PRIMARY KEY; PostgreSQL gets BIGINT identities.
Id = BigInteger().with_variant(Integer(), "sqlite")


def utcnow() -> datetime:
    return datetime.now(UTC)


def iso_utc(moment: datetime | None) -> str | None:
    """ISO 8601 with the UTC offset (SQLite hands back naive datetimes; they are UTC)."""
    if moment is None:
        return None
    if moment.tzinfo is None:
        moment = moment.replace(tzinfo=UTC)
    return moment.isoformat()


class Base(DeclarativeBase):
    pass


class JobState(str, enum.Enum):
    queued = "queued"
    running = "running"
    succeeded = "succeeded"
    failed = "failed"


class TrialState(str, enum.Enum):
    queued = "queued"
    running = "running"
    processed = "processed"
    failed = "failed"


class Role(str, enum.Enum):
    admin = "admin"
    uploader = "uploader"
    clinician = "clinician"
    ci = "ci"


def _enum(kind: type[enum.Enum], name: str) -> Enum:
    return Enum(kind, name=name, native_enum=False, length=16, validate_strings=True)


Timestamp = DateTime(timezone=True)


class Subject(Base):
    __tablename__ = "subjects"
    id: Mapped[int] = mapped_column(Id, primary_key=True)
    code: Mapped[str] = mapped_column(String(64), unique=True)  # lab-assigned, never a name
    height_m: Mapped[float] = mapped_column(Float)
    mass_kg: Mapped[float] = mapped_column(Float)
    document: Mapped[dict[str, Any]] = mapped_column(JSON)  # gaitlab.subject.v1 sans paths
    created_at: Mapped[datetime] = mapped_column(Timestamp, default=utcnow)


class Visit(Base):
    """One session of a subject in the lab (e.g. "pre-op" on 2026-03-02); trials belong to one."""

    __tablename__ = "visits"
    id: Mapped[int] = mapped_column(Id, primary_key=True)
    subject_id: Mapped[int] = mapped_column(ForeignKey("subjects.id", ondelete="CASCADE"), index=True)
    visit_date: Mapped[date] = mapped_column(Date)
    label: Mapped[str] = mapped_column(String(120), default="")
    notes: Mapped[str] = mapped_column(Text, default="")
    created_at: Mapped[datetime] = mapped_column(Timestamp, default=utcnow)


class Trial(Base):
    __tablename__ = "trials"
    id: Mapped[int] = mapped_column(Id, primary_key=True)
    subject_id: Mapped[int] = mapped_column(ForeignKey("subjects.id", ondelete="CASCADE"), index=True)
    visit_id: Mapped[int | None] = mapped_column(
        ForeignKey("visits.id"), nullable=True, index=True
    )  # a visit with trials is not deleted
    sha256: Mapped[str] = mapped_column(String(64), unique=True)
    kind: Mapped[str] = mapped_column(String(16))  # static | walk
    file_name: Mapped[str] = mapped_column(String(255))
    size_bytes: Mapped[int] = mapped_column(BigInteger)
    file_format: Mapped[str] = mapped_column(String(16))  # c3d | vicon-csv
    state: Mapped[TrialState] = mapped_column(_enum(TrialState, "trial_state"), default=TrialState.queued)
    error: Mapped[str | None] = mapped_column(Text, nullable=True)
    result: Mapped[dict[str, Any] | None] = mapped_column(JSON, nullable=True)  # gaitlab.trial.v1
    summary: Mapped[dict[str, Any] | None] = mapped_column(JSON, nullable=True)  # small: cycle, pelvis, …
    provenance: Mapped[dict[str, Any] | None] = mapped_column(JSON, nullable=True)
    job_id: Mapped[int | None] = mapped_column(ForeignKey("jobs.id", ondelete="SET NULL"), nullable=True)
    created_at: Mapped[datetime] = mapped_column(Timestamp, default=utcnow)


class Job(Base):
    __tablename__ = "jobs"
    id: Mapped[int] = mapped_column(Id, primary_key=True)
    kind: Mapped[str] = mapped_column(String(32))
    state: Mapped[JobState] = mapped_column(_enum(JobState, "job_state"), default=JobState.queued)
    payload: Mapped[dict[str, Any]] = mapped_column(JSON)
    idempotency_key: Mapped[str | None] = mapped_column(String(64), nullable=True)
    priority: Mapped[int] = mapped_column(Integer, default=0)  # lower runs first
    attempts: Mapped[int] = mapped_column(Integer, default=0)
    max_attempts: Mapped[int] = mapped_column(Integer, default=3)
    run_after: Mapped[datetime] = mapped_column(Timestamp, default=utcnow)
    lease_expires_at: Mapped[datetime | None] = mapped_column(Timestamp, nullable=True)
    worker_id: Mapped[str | None] = mapped_column(String(128), nullable=True)
    progress: Mapped[float | None] = mapped_column(Float, nullable=True)
    cancel_requested: Mapped[bool] = mapped_column(Boolean, default=False)
    error: Mapped[str | None] = mapped_column(Text, nullable=True)
    result: Mapped[dict[str, Any] | None] = mapped_column(JSON, nullable=True)
    # the token that asked for it (cancel needs it or admin; quotas count by it); None: the system
    owner_token_id: Mapped[int | None] = mapped_column(
        ForeignKey("tokens.id", ondelete="SET NULL"), nullable=True
    )
    created_at: Mapped[datetime] = mapped_column(Timestamp, default=utcnow)
    started_at: Mapped[datetime | None] = mapped_column(Timestamp, nullable=True)
    finished_at: Mapped[datetime | None] = mapped_column(Timestamp, nullable=True)

    __table_args__ = (
        Index("ix_jobs_claim", "state", "priority", "run_after"),
        Index("ix_jobs_owner", "owner_token_id", "kind", "state"),
        Index(
            "uq_jobs_idempotency_live",
            "idempotency_key",
            unique=True,
            postgresql_where=text("state <> 'failed'"),
            sqlite_where=text("state <> 'failed'"),
        ),
    )


class Fit(Base):
    __tablename__ = "fits"
    id: Mapped[int] = mapped_column(Id, primary_key=True)
    subject_id: Mapped[int] = mapped_column(ForeignKey("subjects.id", ondelete="CASCADE"), index=True)
    job_id: Mapped[int | None] = mapped_column(ForeignKey("jobs.id", ondelete="SET NULL"), nullable=True)
    model: Mapped[str] = mapped_column(String(16))
    document: Mapped[dict[str, Any]] = mapped_column(JSON)  # gaitlab.fit.v1
    summary: Mapped[dict[str, Any] | None] = mapped_column(JSON, nullable=True)  # rms, discontinuities, …
    provenance: Mapped[dict[str, Any]] = mapped_column(JSON)  # inputs, parameters, timing
    created_at: Mapped[datetime] = mapped_column(Timestamp, default=utcnow)


class Report(Base):
    __tablename__ = "reports"
    id: Mapped[int] = mapped_column(Id, primary_key=True)
    kind: Mapped[str] = mapped_column(String(16))  # subject | cohort
    subject_id: Mapped[int | None] = mapped_column(
        ForeignKey("subjects.id", ondelete="CASCADE"), nullable=True, index=True
    )
    job_id: Mapped[int | None] = mapped_column(ForeignKey("jobs.id", ondelete="SET NULL"), nullable=True)
    document: Mapped[dict[str, Any]] = mapped_column(JSON)
    digest: Mapped[str | None] = mapped_column(String(64), nullable=True)  # sha256 of the document
    created_at: Mapped[datetime] = mapped_column(Timestamp, default=utcnow)

    __table_args__ = (Index("ix_reports_digest", "kind", "subject_id", "digest"),)


class Regression(Base):
    __tablename__ = "regressions"
    id: Mapped[int] = mapped_column(Id, primary_key=True)
    job_id: Mapped[int | None] = mapped_column(ForeignKey("jobs.id", ondelete="SET NULL"), nullable=True)
    selection: Mapped[dict[str, Any]] = mapped_column(JSON)  # which fits
    tolerance: Mapped[dict[str, Any]] = mapped_column(JSON)
    results: Mapped[list[Any] | None] = mapped_column(JSON, nullable=True)
    passed: Mapped[bool | None] = mapped_column(Boolean, nullable=True)
    created_at: Mapped[datetime] = mapped_column(Timestamp, default=utcnow)


class Token(Base):
    __tablename__ = "tokens"
    id: Mapped[int] = mapped_column(Id, primary_key=True)
    token_hash: Mapped[str] = mapped_column(String(64), unique=True)  # sha256 of the secret
    prefix: Mapped[str] = mapped_column(String(16))  # shown in listings
    role: Mapped[Role] = mapped_column(_enum(Role, "role"))
    name: Mapped[str] = mapped_column(String(128), default="")
    created_at: Mapped[datetime] = mapped_column(Timestamp, default=utcnow)
    last_used_at: Mapped[datetime | None] = mapped_column(Timestamp, nullable=True)
    revoked_at: Mapped[datetime | None] = mapped_column(Timestamp, nullable=True)
    expires_at: Mapped[datetime | None] = mapped_column(Timestamp, nullable=True)  # None: never


class WebSession(Base):
    """A signed-in browser: the cookie carries only `id` (random, 256 bits); sign-out or revoking
    the token deletes the row, which ends the session at once."""

    __tablename__ = "web_sessions"
    id: Mapped[str] = mapped_column(String(64), primary_key=True)
    token_id: Mapped[int] = mapped_column(ForeignKey("tokens.id", ondelete="CASCADE"), index=True)
    created_at: Mapped[datetime] = mapped_column(Timestamp, default=utcnow)
    last_seen_at: Mapped[datetime] = mapped_column(Timestamp, default=utcnow)


class WorkerBeat(Base):
    """One row per queue worker process, renewed while it lives (GET /health counts the fresh ones)."""

    __tablename__ = "workers"
    worker_id: Mapped[str] = mapped_column(String(128), primary_key=True)
    started_at: Mapped[datetime] = mapped_column(Timestamp, default=utcnow)
    beat_at: Mapped[datetime] = mapped_column(Timestamp, default=utcnow)
    state: Mapped[str] = mapped_column(String(32), default="idle")  # idle | running | backoff: why


class Deletion(Base):
    """The trail of a delete (admin only): what went, who deleted it, and the sha256 of every stored
    file that belonged to it (the files stay in the content store; the audit log has a line too)."""

    __tablename__ = "deletions"
    id: Mapped[int] = mapped_column(Id, primary_key=True)
    kind: Mapped[str] = mapped_column(String(16))  # subject | visit | trial
    subject_code: Mapped[str] = mapped_column(String(64))
    detail: Mapped[dict[str, Any]] = mapped_column(JSON)  # ids, dates, trials' sha256
    token_id: Mapped[int | None] = mapped_column(Id, nullable=True)  # no FK: outlives the token
    role: Mapped[str] = mapped_column(String(16))
    created_at: Mapped[datetime] = mapped_column(Timestamp, default=utcnow)
