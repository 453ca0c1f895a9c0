"""Joint moments as a target channel group (pipeline/fit/targets.py, thesis §6.3.7–6.3.8): the
chosen trial's `sagittal.joint_moments_Nm` as the mean, the trials' SD per % of the half cycle,
the default SD where fewer than two trials have a value. Real trial (PiG_Motion3_FF + static);
the "other" trials are copies of it with known changes, so the SD is known exactly."""

from __future__ import annotations

import numpy as np
import pytest

from gaitlab.pipeline.fit import targets as tg
from gaitlab.pipeline.process import process_trial
from tests.conftest import real_trial_path

KEY = ("moments_Nm", "lead_ankle", "")


@pytest.fixture(scope="module")
def trial():
    return process_trial(
        real_trial_path("PiG_Motion3_FF.c3d"), static_path=real_trial_path("PiG_Calibration3_FF.c3d")
    )


def _with_moments(doc, change):
    moments = {name: change(name, list(values)) for name, values in doc.sagittal.joint_moments_Nm.items()}
    return doc.model_copy(update={"sagittal": doc.sagittal.model_copy(update={"joint_moments_Nm": moments})})


def test_the_mean_is_the_trials_own_moments_and_one_trial_gives_the_default(trial):
    t = tg.from_documents(trial)
    for name in tg.MOMENTS:
        expected = np.array(trial.sagittal.joint_moments_Nm[name], float)
        np.testing.assert_array_equal(t.mean[("moments_Nm", name, "")], expected)
        np.testing.assert_array_equal(t.sd[("moments_Nm", name, "")], tg.DEFAULT_SD["moments_Nm"])
    assert t.sd_source == "default"


def test_sd_of_two_trials_differing_by_a_constant(trial):
    """Two trials whose moments differ by 10 N·m everywhere: SD (ddof 1) = 10/√2 at every frame."""
    other = _with_moments(trial, lambda name, v: [x + 10.0 for x in v])
    t = tg.from_documents(trial, [other])
    for name in tg.MOMENTS:
        np.testing.assert_allclose(t.sd[("moments_Nm", name, "")], 10.0 / np.sqrt(2.0), rtol=1e-9)
    np.testing.assert_allclose(
        t.sd[("segment_angles_deg", "lead_tibia", "")], tg.MIN_SD["segment_angles_deg"]
    )
    assert t.sd_source == "trials (n = 2)"


def test_identical_trials_floor_the_moment_sd_and_a_gap_falls_back_to_the_default(trial):
    """Identical moments → SD 0 → MIN_SD (2 N·m); frames where the other trial has no moment
    (null) have one trial only → the default SD there."""
    gap = range(10, 16)
    other = _with_moments(
        trial, lambda name, v: [None if (k in gap and name == KEY[1]) else x for k, x in enumerate(v)]
    )
    t = tg.from_documents(trial, [other])
    sd = t.sd[KEY]
    assert np.all(sd[12:14] == tg.DEFAULT_SD["moments_Nm"])
    assert np.all(sd[:8] == tg.MIN_SD["moments_Nm"]) and np.all(sd[18:] == tg.MIN_SD["moments_Nm"])
    assert np.all(np.isfinite(sd))
    np.testing.assert_array_equal(t.sd[("moments_Nm", "lead_knee", "")], tg.MIN_SD["moments_Nm"])


def test_a_trial_without_moments_has_no_moment_channels(trial):
    """No subject height or mass → null moments: the fit then reports no experimental moments."""
    bare = trial.model_copy(update={"sagittal": trial.sagittal.model_copy(update={"joint_moments_Nm": None})})
    t = tg.from_documents(bare)
    assert not any(key[0] == "moments_Nm" for key in t.mean)
