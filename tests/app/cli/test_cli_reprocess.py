"""`gaitlab reprocess`: a cancelled trial is queued again and processed by a worker; a trial that
has not failed, or does not exist, is exit 2 with one line (both engines)."""

from __future__ import annotations

from gaitlab.app.db.models import Trial, TrialState
from gaitlab.app.jobs.worker import drain
from tests.app.api.test_api import new_subject, upload
from tests.app.cli.test_cli_service import gaitlab


def test_reprocess_a_cancelled_trial(client, settings, db):
    code = new_subject(client)
    trial_id = upload(client, code, "PiG_Calibration3_FF.c3d", kind="static").json()["trial_id"]
    not_failed = gaitlab(settings, "reprocess", str(trial_id))
    assert not_failed.returncode == 2 and "only a trial whose processing failed" in not_failed.stderr
    client.post(f"/jobs/{client.get(f'/trials/{trial_id}').json()['job_id']}/cancel")
    done = gaitlab(settings, "reprocess", "--failed", "--subject", code)
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith(f"trial {trial_id}: job ")
    with db.read() as session:
        assert session.get(Trial, trial_id).state is TrialState.queued
    drain(settings)
    assert client.get(f"/trials/{trial_id}").json()["state"] == "processed"
    assert gaitlab(settings, "reprocess", "--failed").stdout.strip() == "no failed trials"
    missing = gaitlab(settings, "reprocess", "999")
    assert missing.returncode == 2 and missing.stderr.startswith("gaitlab: error: no trial 999")
    assert gaitlab(settings, "reprocess").returncode == 2
