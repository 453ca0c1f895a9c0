"""Joint moments of the trial document against an engine simulation with KNOWN moments
(`gaitlab.pipeline.testing.model_trial`: the Sum model's double support, then Model 5 foot flat), written to C3D
and processed by `process_trial`. The fit's truth nodes are in the chain convention of Model 5's
chain (lead ankle → … → trailing foot); our moments turn the distal segment anticlockwise, so the
stance (lead) columns are +chain and the swing (trail) columns −chain (phase_models._STANCE/_SWING).

The model trial's plates put each foot's COP at a fixed point under mid-foot (the fit does not use
it), so the LEAD leg is checked on the simulation's own points and GRF with the COP that its known
ankle moment implies (its knee and hip then test the recursion); the SWING leg (zero GRF) is
checked through the whole pipeline."""

from __future__ import annotations

import numpy as np
import pytest

import gaitlab.pipeline.kinetics.window_moments as wm
from gaitlab.pipeline.fit import moment_basis
from gaitlab.pipeline.kinetics.leg_inverse_dynamics import SEGMENTS, leg_kinematics, leg_moments_Nm
from gaitlab.pipeline.process import process_trial
from gaitlab.pipeline.testing import model_trial as mt

HEIGHT_M, MASS_KG = 1.75, 70.0
LENGTHS_M = {"foot": 0.15, "tibia": 0.43, "femur": 0.42}
START_S, TOE_OFF_S, END_S = 0.20, 0.30, 0.66


@pytest.fixture(scope="module")
def model(tmp_path_factory):
    path = tmp_path_factory.mktemp("moments") / "half_cycle.c3d"
    segments, _, ss = mt.write_half_cycle_c3d(
        path, HEIGHT_M, MASS_KG, LENGTHS_M, start_s=START_S, toe_off_s=TOE_OFF_S, end_s=END_S
    )
    true = moment_basis.basis(ss.stage.node_times_s, ss.stage.subphases[0].time_s) @ ss.nodes_Nm
    return segments, ss, path, dict(zip(mt.JOINTS, true.T, strict=True))


def _document_moments(path, cutoff_hz):
    saved = wm.CUTOFF_HZ
    try:
        wm.CUTOFF_HZ = cutoff_hz
        doc = process_trial(path)
    finally:
        wm.CUTOFF_HZ = saved
    sag = doc.sagittal
    moments = {
        k: np.array([np.nan if v is None else v for v in vs]) for k, vs in sag.joint_moments_Nm.items()
    }
    return doc, np.array(sag.time_s), moments


def _ss_frames(time_s, ss):
    return np.searchsorted(np.round(time_s, 6), np.round(ss.stage.subphases[0].time_s, 6))


SWING = ("trail_hip", "trail_knee", "trail_ankle")


def _swing_errors(model, cutoff_hz, last=-2):
    """max |ours − truth| / range(truth) per swing joint over the SS frames [2:last]."""
    _, ss, path, true = model
    doc, time_s, moments = _document_moments(path, cutoff_hz)
    frames = _ss_frames(time_s, ss)[2:last]
    errors = {}
    for joint in SWING:
        expected = -true[joint][2:last]
        errors[joint] = np.abs(moments[joint][frames] - expected).max() / max(np.ptp(true[joint]), 0.1)
    return doc, errors


def test_swing_leg_moments_come_back_through_the_pipeline_raw(model):
    """Raw positions: < 1 % of each joint's range (measured: hip 0.03 %, knee 0.2 %, ankle 0.8 %).
    Left out: the toe-off and contact frames and their neighbours, where the accelerations jump and np.gradient's 5-point
    second difference straddles the jump."""
    doc, errors = _swing_errors(model, None)
    assert max(errors.values()) < 0.01, errors
    assert doc.moments_filter is None


def test_low_pass_cost_on_the_swing_leg(model):
    """The simulation ends in a held pose (a velocity step at the trailing contact) and its toe-off
    has an acceleration step, so a low-pass smears them. Over the SS frames up to 0.13 s before
    the contact: 30 Hz < 3 % (measured 0.7–1.6 %); 6 Hz, the document's default, 23–50 % of these
    small ramps' ranges (trail hip range 77 N·m: ~18 N·m): the cost of 6 Hz at kinks."""
    _, errors_30 = _swing_errors(model, 30.0, last=-14)
    doc, errors_6 = _swing_errors(model, 6.0, last=-14)
    assert max(errors_30.values()) < 0.03, errors_30
    assert all(errors_30[j] < errors_6[j] < 0.7 for j in SWING), (errors_30, errors_6)
    assert doc.moments_filter.cutoff_hz == 6.0 and doc.moments_filter.kind.startswith("butterworth")


def test_lead_leg_recursion_on_the_simulation(model):
    segments, ss, _, true = model
    legs = tuple(segments[n] for n in SEGMENTS)
    points = np.stack([ss.points_m[n] for n in ("lead_met", "lead_ankle", "lead_knee", "hip")], axis=1)
    kin = leg_kinematics(points, 100.0, legs)
    grf = ss.grf_N
    at_met = leg_moments_Nm(kin, legs, grf, points[:, 0])
    cop = points[:, 0].copy()
    cop[:, 0] += (at_met[:, 0] - true["lead_ankle"]) / grf[:, 1]  # the COP the known ankle moment implies
    mine = leg_moments_Nm(kin, legs, grf, cop)
    inner = slice(2, -2)
    for j, joint in enumerate(("lead_ankle", "lead_knee", "lead_hip")):
        err = np.abs(mine[inner, j] - true[joint][inner]).max() / np.abs(true[joint]).max()
        assert err < 0.01, (joint, err)  # measured: knee 3e-5, hip 7e-4


def test_unknown_stance_grf_gives_null_moments_with_a_warning(model):
    """The trailing foot is on the ground at the window's last frame but its plate loads one
    analog sample later (model_trial): GRF unknown there, so its moments are null, and only its."""
    doc, _, moments = _document_moments(model[2], wm.CUTOFF_HZ)
    grf = doc.sagittal.grf_percent_bw
    for role in ("lead", "trail"):
        unknown = np.array([v is None for v in getattr(grf, role).y])
        for joint in ("ankle", "knee", "hip"):
            np.testing.assert_array_equal(np.isnan(moments[f"{role}_{joint}"]), unknown)
    assert np.isnan(moments["trail_hip"][-1]) and np.isfinite(moments["lead_hip"]).all()
    assert any("joint moments is unknown" in w for w in doc.warnings)


def test_without_subject_height_moments_are_null_with_a_warning(model):
    import dataclasses

    from gaitlab.pipeline.io.read import read_trial
    from gaitlab.pipeline.process import process_read_trial

    path = model[2]
    trial = read_trial(path)
    trial = dataclasses.replace(trial, subject=dataclasses.replace(trial.subject, height_mm=None))
    doc = process_read_trial(trial, path)
    assert doc.sagittal.joint_moments_Nm is None and doc.normalised.joint_moments_Nm is None
    assert doc.moments_filter is None
    assert any("joint moments are null" in w for w in doc.warnings)
