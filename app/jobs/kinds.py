"""The job kinds: each kind's name, typed payload and policy, declared once; call sites enqueue
through the kind object (`PROCESS_TRIAL.enqueue(session, TrialJob(trial_id=7), …)`), never by a
name string. What a kind *does* (prepare, compute in a child, store) is in
`gaitlab.app.jobs.steps`; what happens when one of its jobs has finally failed is declared here
(`on_failed`) and run by the queue in the same transaction as the failure, whichever way it ends
(last attempt, cancel, lease expiry: `gaitlab.app.jobs.queue`).

Policy, one table (`KINDS`):

    kind            priority  attempts  time limit  memory   quota per token (live jobs)
    process_trial   0         settings  settings    settings 200
    fit             10        settings  settings    settings 10
    subject_report  20        3         120 s       1024 MB  10
    cohort_report   20        3         300 s       2048 MB  5
    regression      30        1         settings    settings 3

Lower priority values are claimed first (a new trial's processing overtakes queued fits, fits
overtake regressions). "settings": GAITLAB_MAX_ATTEMPTS, GAITLAB_JOB_TIME_LIMIT_S,
GAITLAB_JOB_MEMORY_MB. The quota counts the token's queued + running jobs of that kind; asking
again for a live job (same idempotency key) does not count. Jobs enqueued without an owner (the
command line, the system) have no quota.

Kinds that only tests use (noop, sleep, crash, record) are not in this table: tests register
them (`register(kind)`; tests/queue_kinds.py). A worker started with
`GAITLAB_JOB_KIND_MODULES=mod1,mod2` imports those modules when it meets a kind it does not know,
so that they can register theirs (tests, or an operator's deployment check).
"""

from __future__ import annotations

import importlib
import os
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

from pydantic import BaseModel, ConfigDict, Field
from sqlalchemy.orm import Session

from gaitlab.app.core.config import Settings
from gaitlab.app.db.models import Job, Regression, Trial, TrialState
from gaitlab.app.jobs import queue

KIND_MODULES_ENV = "GAITLAB_JOB_KIND_MODULES"


class Payload(BaseModel):
    """A job's payload: validated when enqueued and when a worker reads it back."""

    model_config = ConfigDict(extra="forbid", frozen=True)


class TrialJob(Payload):
    trial_id: int = Field(ge=1)


class FitJob(Payload):
    subject_id: int = Field(ge=1)
    model: str = Field(pattern="^(sum|continuous)$")
    trial_id: int | None = Field(None, ge=1)
    seed: int = Field(0, ge=0)


class SubjectReportJob(Payload):
    subject_id: int = Field(ge=1)


class CohortReportJob(Payload):
    pass


class RegressionJob(Payload):
    regression_id: int = Field(ge=1)


P = TypeVar("P", bound=BaseModel)


@dataclass(frozen=True)
class Policy:
    """How the queue treats a kind's jobs. None: the service-wide setting."""

    priority: int = 0  # lower is claimed first
    max_attempts: int | None = None  # GAITLAB_MAX_ATTEMPTS
    time_limit_s: float | None = None  # GAITLAB_JOB_TIME_LIMIT_S (the child is killed after it)
    memory_mb: int | None = None  # GAITLAB_JOB_MEMORY_MB (the child's RLIMIT_AS)
    quota: int | None = None  # live (queued + running) jobs per owner token

    def time_limit(self, settings: Settings) -> float:
        return self.time_limit_s or settings.job_time_limit_s

    def memory(self, settings: Settings) -> int:
        return self.memory_mb or settings.job_memory_mb


@dataclass(frozen=True)
class JobKind(Generic[P]):
    """A kind of job: its name in the `jobs` table, its payload type, its policy and what to do
    when one of its jobs has finally failed."""

    name: str
    payload_type: type[P]
    policy: Policy = Policy()
    on_failed: Callable[[Session, P, str], None] | None = None

    def enqueue(
        self,
        session: Session,
        payload: P,
        *,
        max_attempts: int,
        owner_token_id: int | None = None,
        idempotency_key: str | None = None,
    ) -> tuple[Job, bool]:
        """Queue a job of this kind (or give the live one with the same idempotency key).
        `max_attempts`: the service's setting, unless the kind's policy sets its own.
        Returns (job, created); QuotaExceeded past the owner's quota."""
        if not isinstance(payload, self.payload_type):
            raise TypeError(f"{self.name} takes a {self.payload_type.__name__}, not {type(payload).__name__}")
        return queue.enqueue(
            session,
            self.name,
            payload.model_dump(mode="json"),
            max_attempts=self.policy.max_attempts or max_attempts,
            idempotency_key=idempotency_key,
            priority=self.policy.priority,
            owner_token_id=owner_token_id,
            quota=self.policy.quota,
        )

    def parse(self, payload: dict[str, Any]) -> P:
        return self.payload_type.model_validate(payload)

    def _failed(self, session: Session, job: queue.ClaimedJob, reason: str) -> None:
        if self.on_failed is not None:
            self.on_failed(session, self.parse(job.payload), reason)


# --- what a final failure does ------------------------------------------------------------------


def _trial_failed(session: Session, payload: TrialJob, reason: str) -> None:
    trial = session.get(Trial, payload.trial_id)
    if trial is not None:
        trial.state, trial.error = TrialState.failed, reason


def _regression_failed(session: Session, payload: RegressionJob, reason: str) -> None:
    regression = session.get(Regression, payload.regression_id)
    if regression is not None:
        regression.passed = False


PROCESS_TRIAL = JobKind("process_trial", TrialJob, Policy(priority=0, quota=200), _trial_failed)
FIT = JobKind("fit", FitJob, Policy(priority=10, quota=10))
SUBJECT_REPORT = JobKind(
    "subject_report",
    SubjectReportJob,
    Policy(priority=20, max_attempts=3, time_limit_s=120, memory_mb=1024, quota=10),
)
COHORT_REPORT = JobKind(
    "cohort_report",
    CohortReportJob,
    Policy(priority=20, max_attempts=3, time_limit_s=300, memory_mb=2048, quota=5),
)
REGRESSION = JobKind(
    "regression", RegressionJob, Policy(priority=30, max_attempts=1, quota=3), _regression_failed
)

KINDS: dict[str, JobKind[Any]] = {}


def register(kind: JobKind[Any]) -> JobKind[Any]:
    """Make a kind known to this process (its name must be new, or the same object)."""
    if KINDS.get(kind.name, kind) is not kind:
        raise ValueError(f"a different job kind named {kind.name!r} is registered already")
    KINDS[kind.name] = kind
    queue.on_final_failure(kind.name, kind._failed)
    return kind


for _kind in (PROCESS_TRIAL, FIT, SUBJECT_REPORT, COHORT_REPORT, REGRESSION):
    register(_kind)


def kind_named(name: str) -> JobKind[Any] | None:
    """The registered kind of this name, importing GAITLAB_JOB_KIND_MODULES first if needed."""
    if name not in KINDS:
        for module in filter(None, os.environ.get(KIND_MODULES_ENV, "").split(",")):
            importlib.import_module(module.strip())
    return KINDS.get(name)
