"""Final states in one place, text that cannot break a store, priorities and quotas — on SQLite
and PostgreSQL (issue 15 items 2, 3, 5).

Every way a job ends failed (last attempt, cancel of a queued job, cancel of a running one, lease
expiry on the last attempt) runs its kind's handler in the same transaction: a trial is never left
"queued", a regression gets passed = false. Errors and results with lone surrogates and control
characters are stored cleaned, never raising.
"""

from __future__ import annotations

from datetime import timedelta

import pytest
import queue_kinds
from sqlalchemy import update

from gaitlab.app.core.text import safe_json, safe_text
from gaitlab.app.db.models import Job, JobState, Regression, Trial, TrialState
from gaitlab.app.jobs import kinds, queue
from gaitlab.app.jobs.worker import drain

from svc_helpers import add_subject_with_queued_trial


def claim(db, worker="w1"):
    with db.write() as session:
        return queue.claim(session, worker, 30.0, postgres=not db.sqlite)


def _trial_with_job(db, max_attempts=3) -> tuple[int, int]:
    with db.write() as session:
        _, trial = add_subject_with_queued_trial(session)
        job, _ = kinds.PROCESS_TRIAL.enqueue(
            session, kinds.TrialJob(trial_id=trial.id), max_attempts=max_attempts
        )
        trial.job_id = job.id
        return trial.id, job.id


def _trial(db, trial_id) -> Trial:
    with db.read() as session:
        return session.get(Trial, trial_id)


def test_cancel_of_a_queued_job_fails_its_trial(db):
    trial_id, job_id = _trial_with_job(db)
    with db.write() as session:
        assert queue.cancel(session, job_id).state is JobState.failed
    trial = _trial(db, trial_id)
    assert trial.state is TrialState.failed and trial.error == queue.CANCELLED


def test_cancel_of_a_running_job_fails_its_trial_when_the_worker_stops_it(db):
    trial_id, job_id = _trial_with_job(db)
    held = claim(db)
    with db.write() as session:
        queue.cancel(session, job_id)
    with db.write() as session:
        assert queue.heartbeat(session, held, 10.0) is queue.Beat.cancel
        queue.fail_attempt(session, held, queue.CANCELLED, base_backoff_s=0, retryable=False)
    assert _trial(db, trial_id).state is TrialState.failed


@pytest.mark.parametrize("max_attempts", [1, 2])
def test_lease_expiry_fails_the_trial_on_the_last_attempt_only(db, max_attempts):
    trial_id, job_id = _trial_with_job(db, max_attempts=max_attempts)
    claim(db)
    with db.write() as session:
        session.execute(
            update(Job)
            .where(Job.id == job_id)
            .values(lease_expires_at=queue.now_utc() - timedelta(seconds=1))
        )
    with db.write() as session:
        assert queue.reap_expired(session, base_backoff_s=0.0) == 1
    trial = _trial(db, trial_id)
    if max_attempts == 1:
        assert trial.state is TrialState.failed and "lease expired" in trial.error
    else:
        assert trial.state is TrialState.queued  # it will be tried again


def test_cancelled_regression_has_passed_false(db):
    with db.write() as session:
        regression = Regression(selection={}, tolerance={})
        session.add(regression)
        session.flush()
        job, _ = kinds.REGRESSION.enqueue(
            session, kinds.RegressionJob(regression_id=regression.id), max_attempts=3
        )
        regression_id, job_id = regression.id, job.id
    assert job.max_attempts == 1  # the kind's own policy
    with db.write() as session:
        queue.cancel(session, job_id)
    with db.read() as session:
        assert session.get(Regression, regression_id).passed is False


def test_a_lone_surrogate_in_a_failure_is_stored_cleaned(db, settings):
    """`RH\\xC9E` decoded with surrogateescape gives '\\udcc9': the worker must store the reason."""
    with db.write() as session:
        job, _ = queue.enqueue(session, queue_kinds.CRASH.name, {"how": "text"}, max_attempts=3)
    assert drain(settings) == 1
    with db.read() as session:
        row = session.get(Job, job.id)
    assert row.state is JobState.failed
    assert row.error == "marker 'RH\ufffdE' evil is not in the file"


def test_a_lone_surrogate_in_a_result_is_stored_cleaned(db, settings):
    with db.write() as session:
        job, _ = queue.enqueue(session, queue_kinds.RECORD.name, {"text": True}, max_attempts=3)
    assert drain(settings) == 1
    with db.read() as session:
        row = session.get(Job, job.id)
    assert row.state is JobState.succeeded
    assert row.result == {"label": "L\ufffd\ufffd\ufffd", "nan": None}


def test_safe_text_and_json():
    assert safe_text("plain") == "plain"
    assert safe_text("a\udcc9b\x00c\u202ed\n") == "a\ufffdbcd\n"
    assert safe_json({"k\udcff": [float("inf"), ("x\x1b",)]}) == {"k\ufffd": [None, ["x"]]}


def test_priorities_a_trial_before_fits_before_regressions(db):
    """30 fits queued first, then a regression and a trial's processing: the trial is claimed
    first, then the fits (oldest first), the regression last."""
    with db.write() as session:
        for seed in range(30):
            kinds.FIT.enqueue(session, kinds.FitJob(subject_id=1, model="sum", seed=seed), max_attempts=3)
        kinds.REGRESSION.enqueue(session, kinds.RegressionJob(regression_id=1), max_attempts=1)
        kinds.PROCESS_TRIAL.enqueue(session, kinds.TrialJob(trial_id=1), max_attempts=3)
    order = [claim(db, f"w{i}").kind for i in range(32)]
    assert order == ["process_trial"] + ["fit"] * 30 + ["regression"]


def test_quota_counts_one_tokens_live_jobs_of_a_kind(db, tokens):
    with db.read() as session:
        from gaitlab.app.db.models import Token

        owner, other = [t.id for t in session.query(Token).order_by(Token.id).limit(2)]
    noop = queue_kinds.NOOP  # quota 2
    with db.write() as session:
        noop.enqueue(session, queue_kinds.AnyPayload(i=1), max_attempts=1, owner_token_id=owner)
        noop.enqueue(
            session,
            queue_kinds.AnyPayload(i=2),
            max_attempts=1,
            owner_token_id=owner,
            idempotency_key="k" * 64,
        )
        # asking again for a live job is not a new job
        noop.enqueue(
            session,
            queue_kinds.AnyPayload(i=2),
            max_attempts=1,
            owner_token_id=owner,
            idempotency_key="k" * 64,
        )
    with pytest.raises(queue.QuotaExceeded, match="quota 2"), db.write() as session:
        noop.enqueue(session, queue_kinds.AnyPayload(i=3), max_attempts=1, owner_token_id=owner)
    with db.write() as session:  # another token is not held up
        noop.enqueue(session, queue_kinds.AnyPayload(i=3), max_attempts=1, owner_token_id=other)
    with db.write() as session:  # a finished job frees a slot
        held = queue.claim(session, "w", 30.0, postgres=not db.sqlite)
        queue.succeed(session, held, {})
    with db.write() as session:
        noop.enqueue(session, queue_kinds.AnyPayload(i=4), max_attempts=1, owner_token_id=owner)


def test_quota_holds_under_concurrent_requests(db, tokens):
    """8 threads ask at once for distinct jobs of one token with quota 2: exactly 2 are queued."""
    import threading

    with db.read() as session:
        from gaitlab.app.db.models import Token

        owner = session.query(Token).order_by(Token.id).first().id
    outcomes: list[str] = []
    start = threading.Barrier(8)

    def ask(i):
        start.wait()
        try:
            with db.write() as session:
                queue_kinds.NOOP.enqueue(
                    session, queue_kinds.AnyPayload(i=i), max_attempts=1, owner_token_id=owner
                )
            outcomes.append("queued")
        except queue.QuotaExceeded:
            outcomes.append("refused")

    threads = [threading.Thread(target=ask, args=(i,)) for i in range(8)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert sorted(outcomes) == ["queued"] * 2 + ["refused"] * 6
    with db.read() as session:
        assert queue.state_counts(session) == {"queued": 2}


def test_cancel_needs_the_owner(db, tokens):
    with db.read() as session:
        from gaitlab.app.db.models import Token

        owner, other = [t.id for t in session.query(Token).order_by(Token.id).limit(2)]
    with db.write() as session:
        job, _ = queue.enqueue(session, "noop", {}, max_attempts=1, owner_token_id=owner)
    with pytest.raises(queue.NotYourJob), db.write() as session:
        queue.cancel(session, job.id, by_token_id=other)
    with db.write() as session:
        assert queue.cancel(session, job.id, by_token_id=owner).state is JobState.failed


def test_payloads_are_typed():
    with pytest.raises(TypeError, match="TrialJob"):
        kinds.PROCESS_TRIAL.enqueue(None, kinds.FitJob(subject_id=1, model="sum"), max_attempts=1)
    with pytest.raises(ValueError):
        kinds.TrialJob(trial_id=1, extra=2)


def test_test_only_kinds_are_not_in_the_product(tmp_path):
    """A fresh interpreter with the product alone knows only the product's kinds."""
    import subprocess
    import sys

    code = "from gaitlab.app.jobs import steps, kinds; print(sorted(steps.STEPS), sorted(kinds.KINDS))"
    out = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        check=True,
        env={"PATH": "/usr/bin", "HOME": str(tmp_path)},
    ).stdout
    for name in ("noop", "sleep", "crash", "record"):
        assert name not in out
    assert "process_trial" in out and "regression" in out
