"""What a job is about deleted while the job runs (after its inputs were read, before its result is
stored): the job fails with a reason, not retried, and the worker carries on. (The store steps
looked the row up without checking; the missing trial raised AttributeError, the deleted
subject's report an IntegrityError, either of which ended the worker process.)"""

from __future__ import annotations

import dataclasses

import pytest

from gaitlab.app.db.models import Job, JobState, Subject, Trial
from gaitlab.app.jobs import kinds, steps
from gaitlab.app.jobs.worker import drain

from svc_helpers import add_subject_with_queued_trial


def _subject_with_trial(db) -> tuple[int, int]:
    with db.write() as session:
        subject, trial = add_subject_with_queued_trial(session)
        return subject.id, trial.id


def _deleting_after_prepare(monkeypatch, db, kind: kinds.JobKind, victim, compute=None) -> None:
    """The kind's steps with `victim` (a model, an id) deleted once the job's inputs are read."""
    real = steps.STEPS[kind.name]
    model, row_id = victim

    def prepare(session, payload, ctx):
        data = real.prepare_fn(session, payload, ctx)
        with db.write() as other:
            other.delete(other.get_one(model, row_id))
        return data

    changed = dataclasses.replace(real, prepare_fn=prepare, compute=compute or real.compute)
    monkeypatch.setitem(steps.STEPS, kind.name, changed)


def _processed_document(data: dict, progress) -> dict:
    """What process_trial's compute returns, without a file to process."""
    return {
        "document": {},
        "wall_s": 0.0,
        "static_sha256": None,
        "marker_map": None,
        "height_m": 1.7,
        "mass_kg": 70.0,
    }


@pytest.mark.parametrize("what", ["trial", "subject_report"])
def test_a_job_whose_row_is_deleted_while_it_runs_fails_with_a_reason(db, settings, monkeypatch, what):
    subject_id, trial_id = _subject_with_trial(db)
    with db.write() as session:
        if what == "trial":
            kind, victim, compute = kinds.PROCESS_TRIAL, (Trial, trial_id), _processed_document
            job, _ = kind.enqueue(session, kinds.TrialJob(trial_id=trial_id), max_attempts=3)
        else:
            kind, victim, compute = kinds.SUBJECT_REPORT, (Subject, subject_id), None
            job, _ = kind.enqueue(session, kinds.SubjectReportJob(subject_id=subject_id), max_attempts=3)
        job_id = job.id
    _deleting_after_prepare(monkeypatch, db, kind, victim, compute)

    assert drain(settings) == 1  # the worker did not die storing the result
    with db.read() as session:
        row = session.get_one(Job, job_id)
    expected = f"trial {trial_id}" if what == "trial" else f"subject {subject_id}"
    assert row.state is JobState.failed, row.error
    assert row.error == f"{expected} no longer exists"
    assert row.attempts == 1  # not retried
