"""The fit job's inputs are the stored trial documents (nothing re-processed): a fit asked for
before its trial is processed waits for it, the documents handed to the fit are the stored ones, a
trial whose processing failed is a 409, and a subject corrected after processing is refused by the
fit with a reason, not fitted wrongly."""

from __future__ import annotations

import pytest

from gaitlab.app.db.models import Subject, Trial, TrialState
from gaitlab.app.jobs.worker import drain
from gaitlab.app.services.subjects import NotReady, fit_subject_of, subject_input, trial_documents
from gaitlab.pipeline.documents.trial import TrialDocument
from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.fit.subject_fit import fit_subject
from tests.conftest import real_trial_path


def _upload(client, code, name, kind="walk"):
    r = client.post(
        f"/subjects/{code}/trials",
        params={"kind": kind},
        files={"file": (name, real_trial_path(name).read_bytes(), "application/octet-stream")},
    )
    assert r.status_code == 201, r.text
    return r.json()


def test_fit_inputs_are_the_stored_trial_documents(client, settings, db):
    r = client.post(
        "/subjects", json={"schema": "gaitlab.subject.v1", "id": "FIT1", "height_m": 1.76, "mass_kg": 74.0}
    )
    assert r.status_code == 201, r.text
    static = _upload(client, "FIT1", "PiG_Calibration3_FF.c3d", kind="static")
    walk = _upload(client, "FIT1", "PiG_Motion3_FF.c3d")
    early = client.post("/subjects/FIT1/fits", json={"model": "sum"})
    assert early.status_code == 202, early.text
    with db.read() as session:
        waiting, _ = subject_input(session, session.query(Subject).filter_by(code="FIT1").one())
        with pytest.raises(NotReady, match=f"trial\\(s\\) {walk['trial_id']} \\(queued\\)"):
            trial_documents(waiting)
    processing = client.get(f"/trials/{walk['trial_id']}").json()["job_id"]
    assert drain(settings) >= 2
    assert client.get(f"/jobs/{processing}").json()["state"] == "succeeded"
    again = client.post("/subjects/FIT1/fits", json={"model": "sum"})
    assert again.json() == early.json()  # the same inputs: the same job
    with db.read() as session:
        subject = session.query(Subject).filter_by(code="FIT1").one()
        trials, shas = subject_input(session, subject)
        documents = trial_documents(trials)
        person = fit_subject_of(subject)
    assert [type(d) for d in documents] == [TrialDocument]
    assert documents[0].source.sha256 == walk["sha256"] == shas["fit_trial"]
    assert set(shas.values()) == {walk["sha256"], static["sha256"]}
    assert (person.id, person.height_m, person.mass_kg) == ("FIT1", 1.76, 74.0)
    # the subject's mass corrected after processing: the stored trials no longer fit it
    assert client.patch("/subjects/FIT1", json={"mass_kg": 80.0}).status_code == 200
    with db.read() as session:
        person = fit_subject_of(session.query(Subject).filter_by(code="FIT1").one())
    with pytest.raises(GaitlabError, match=r"processed with a body weight of 725\.9 N"):
        fit_subject(person, documents)


def test_a_fit_of_a_trial_whose_processing_failed_is_a_conflict(client, db):
    r = client.post(
        "/subjects", json={"schema": "gaitlab.subject.v1", "id": "FIT2", "height_m": 1.76, "mass_kg": 74.0}
    )
    assert r.status_code == 201, r.text
    walk = _upload(client, "FIT2", "PiG_Motion3_FF.c3d")
    with db.write() as session:  # as the processing job records a failure
        trial = session.get(Trial, walk["trial_id"])
        trial.state, trial.error = TrialState.failed, "no force plate data"
    for body in ({"model": "sum"}, {"model": "sum", "trial_id": walk["trial_id"]}):
        r = client.post("/subjects/FIT2/fits", json=body)
        assert r.status_code == 409 and "failed processing (no force plate data)" in r.json()["detail"], (
            r.text
        )
