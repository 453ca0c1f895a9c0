"""Recovery through the public paths (issue 4): a Model 5 single-support simulation with known moment
nodes and initial state → `Trial` (gaitlab.pipeline.testing.model_trial) → C3D → `process_trial` → `fit_subject`
with the same anthropometry → the single-support moments come back to < 1 % and the cost is ~0.

Measures (noise-free): moments = relative RMS over the 21 × 6 single-support nodes
(‖fitted − true‖ / ‖true‖); cost = Σ of the fit's single-support Eq. 4.21 terms (RMS in SDs, one
trial so the default SDs: 10 mm, 5 %BW). The double support of this trial is the model's initial
pose held still (not a model simulation), so it is not a recovery target here.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from fit_helpers import fit_files

from gaitlab.pipeline.io.c3d_writer import write_c3d
from gaitlab.pipeline.process import process_trial
from gaitlab.pipeline.testing import model_trial as mt

HEIGHT_M, MASS_KG = 1.75, 70.0
LENGTHS_M = {"foot": 0.15, "tibia": 0.43, "femur": 0.42}
START_S, TOE_OFF_S, END_S = 0.20, 0.30, 0.66
# The fits here recover the truth with the ridge towards the trial's inverse dynamics off: the model
# trial's plates put the stance foot's COP at a fixed point, so its stance inverse dynamics is not the
# truth (test_experimental_moments_have_the_fits_sign_convention), and a ridge to it would bias them.
NO_ID_RIDGE = {"id_ridge_sd_Nm_per_kg": None}


@pytest.fixture(scope="module")
def truth():
    segments, hat_m = mt.subject_segments(HEIGHT_M, MASS_KG, LENGTHS_M)
    return mt.single_support_truth(segments, hat_m, MASS_KG, toe_off_s=TOE_OFF_S, end_s=END_S)


@pytest.fixture(scope="module")
def c3d_path(truth, tmp_path_factory):
    path = tmp_path_factory.mktemp("model_trial") / "model5.c3d"
    write_c3d(mt.model_trial(truth, start_s=START_S, height_mm=HEIGHT_M * 1000.0), path)
    return path


@pytest.fixture(scope="module")
def heavier_c3d_path(truth, tmp_path_factory):
    """The same walk by a subject 1.1× as heavy: every segment mass and the body weight ×1.1 need
    every force ×1.1 for the same kinematics, so the plates read 1.1× and the file says 77 kg."""
    trial = mt.model_trial(truth, start_s=START_S, height_mm=HEIGHT_M * 1000.0)
    plates = tuple(
        dataclasses.replace(
            p, force_N=1.1 * p.force_N, moment_Nmm=1.1 * p.moment_Nmm, free_moment_Nmm=1.1 * p.free_moment_Nmm
        )
        for p in trial.plates
    )
    subject = dataclasses.replace(trial.subject, mass_kg=1.1 * MASS_KG)
    path = tmp_path_factory.mktemp("model_trial") / "model5_heavier.c3d"
    write_c3d(dataclasses.replace(trial, plates=plates, subject=subject), path)
    return path


def _subject(path, mass_kg=MASS_KG, lengths=LENGTHS_M):
    return {
        "schema": "gaitlab.subject.v1",
        "id": "model5",
        "height_m": HEIGHT_M,
        "mass_kg": mass_kg,
        "trials": [str(path)],
        "fit_trial": str(path),
        "segment_lengths_m": dict(lengths),
    }


@pytest.fixture(scope="module")
def fit(c3d_path):
    return fit_files(_subject(c3d_path), settings=NO_ID_RIDGE)


def _ss(doc):
    return next(s for s in doc["solution"]["stages"] if s["name"] == "ss")


def _relative_rms(fitted, true):
    return float(np.linalg.norm(np.asarray(fitted) - true) / np.linalg.norm(true))


def test_the_truth_is_a_plausible_model5_single_support(truth):
    assert np.degrees(np.abs(truth.hat_angle_rad)).max() < 0.01  # upright HAT (the trial's)
    angles = np.degrees(truth.states[:, :6] + np.array(truth.stage.subphases[0].model.angle_offset_rad))
    assert np.all(angles[:, 1] - angles[:, 0] >= 0) and np.all(angles[:, 3] - angles[:, 4] >= 0)  # knees
    assert truth.points_m["hip"][-1, 0] - truth.points_m["hip"][0, 0] > 0.3  # the body walks forward
    assert 0.5 < truth.grf_N[:, 1].mean() / (MASS_KG * mt.G_M_S2) < 1.2
    assert np.ptp(truth.nodes_Nm, axis=0).max() > 50.0  # moments really vary


def test_process_trial_gives_back_the_model_joint_centres_and_grf(truth, c3d_path):
    doc = process_trial(c3d_path)
    c = doc.cycle
    assert c.lead_side == "right" and abs(c.start_s - START_S) < 0.005
    assert abs(c.toe_off_s - TOE_OFF_S) < 0.005 and abs(c.end_s - END_S) < 0.005
    t = np.asarray(doc.sagittal.time_s)
    ss = np.flatnonzero(t >= TOE_OFF_S - 1e-9)
    origin = None
    for name in ("hip", "lead_knee", "trail_knee", "trail_ankle", "trail_met"):
        got = np.array(doc.sagittal.joint_centres_mm[name], float)[ss]
        want = 1000.0 * truth.points_m[name]
        origin = want[0, 0] - got[0, 0] if origin is None else origin
        np.testing.assert_allclose(got + [origin, 0.0], want, atol=0.01)  # mm (C3D float32)
    bw = MASS_KG * mt.G_M_S2
    np.testing.assert_allclose(
        np.array(doc.sagittal.grf_percent_bw.lead.y, float)[ss], 100.0 * truth.grf_N[:, 1] / bw, atol=1e-4
    )
    np.testing.assert_allclose(np.array(doc.sagittal.grf_percent_bw.trail.y, float)[ss], 0.0, atol=1e-9)


def test_fit_subject_recovers_the_single_support_moments_and_state(truth, fit):
    ss = _ss(fit)
    ok = {o["stage"]: o["success"] for o in fit["optimiser"]}
    assert ok["ss"]
    np.testing.assert_allclose(ss["node_times_s"], truth.stage.node_times_s, atol=1e-9)
    assert _relative_rms(ss["nodes_Nm"], truth.nodes_Nm) < 0.01  # measured 1.8e-4
    n = len(truth.x0) // 2
    np.testing.assert_allclose(ss["initial_state"]["theta_rad"], truth.x0[:n], atol=1e-4)
    np.testing.assert_allclose(ss["initial_state"]["omega_rad_s"], truth.x0[n:], atol=2e-3)


def test_the_single_support_cost_is_about_zero(fit):
    terms = {k: v for k, v in fit["cost"]["terms"].items() if k.startswith("ss.")}
    assert len(terms) >= 16  # joint centres and GRF
    assert sum(terms.values()) < 0.01  # in SDs; measured 7e-4


def test_the_moments_trajectory_is_recovered(truth, fit):
    pred = fit["predicted"]
    t = np.asarray(pred["time_s"])
    ss = np.flatnonzero(t >= TOE_OFF_S - 1e-9)
    from gaitlab.pipeline.fit.moment_basis import basis

    true_Nm = basis(truth.stage.node_times_s, t[ss]) @ truth.nodes_Nm  # (k, 6) chain convention
    fitted = basis(truth.stage.node_times_s, t[ss]) @ np.asarray(_ss(fit)["nodes_Nm"])
    assert _relative_rms(fitted, true_Nm) < 0.01


def test_a_heavier_subject_scales_the_moments_and_keeps_the_cost(heavier_c3d_path, truth):
    """Physics: with every segment mass and the body weight ×1.1 (same lengths), the same kinematics
    and %BW GRF (plates ×1.1 / weight ×1.1) need moments ×1.1 exactly; the fit finds that (so the
    check can fail)."""
    doc = fit_files(_subject(heavier_c3d_path, mass_kg=MASS_KG * 1.1), settings=NO_ID_RIDGE)
    nodes = np.asarray(_ss(doc)["nodes_Nm"])
    assert _relative_rms(nodes, truth.nodes_Nm) > 0.05  # not the truth any more
    assert _relative_rms(nodes, 1.1 * truth.nodes_Nm) < 0.01  # but exactly 1.1 × it
    assert sum(v for k, v in doc["cost"]["terms"].items() if k.startswith("ss.")) < 0.01


def test_a_wrong_femur_length_does_not_recover(c3d_path, truth):
    doc = fit_files(_subject(c3d_path, lengths=dict(LENGTHS_M, femur=0.44)), settings=NO_ID_RIDGE)
    assert _relative_rms(_ss(doc)["nodes_Nm"], truth.nodes_Nm) > 0.05  # measured 0.15
    assert sum(v for k, v in doc["cost"]["terms"].items() if k.startswith("ss.")) > 1.0  # measured 5.7


def test_two_identical_trials_floor_the_sd_and_still_recover(c3d_path, truth, tmp_path):
    """SD of identical trials is 0: targets.py floors it (MIN_SD: 2 mm, 0.5°, 1 %BW, 2 N·m)."""
    copy = tmp_path / "model5_copy.c3d"
    copy.write_bytes(c3d_path.read_bytes())
    subject = _subject(c3d_path)
    subject["trials"] = [str(c3d_path), str(copy)]
    doc = fit_files(subject, settings=NO_ID_RIDGE)
    assert doc["target"]["sd_source"] == "trials (n = 2)"
    sd = doc["experimental"]["joint_centres_mm"]["hip"]["sd"]
    assert np.allclose(sd, 2.0)
    assert _relative_rms(_ss(doc)["nodes_Nm"], truth.nodes_Nm) < 0.01  # measured 1.9e-4
    assert sum(v for k, v in doc["cost"]["terms"].items() if k.startswith("ss.")) < 0.05  # measured 4e-3
    hip = doc["experimental"]["moments_Nm"]["lead_hip"]  # moments too: floored at 2 N·m
    assert all(v is not None for v in hip["mean"]) and np.allclose(hip["sd"], 2.0)


# ---- the full Sum model: a double-support closed-chain simulation, then Model 5 from its end state ----


@pytest.fixture(scope="module")
def half_cycle(tmp_path_factory):
    path = tmp_path_factory.mktemp("model_trial") / "half_cycle.c3d"
    _, ds, ss = mt.write_half_cycle_c3d(
        path, HEIGHT_M, MASS_KG, LENGTHS_M, start_s=START_S, toe_off_s=TOE_OFF_S, end_s=END_S
    )
    return ds, ss, path


def test_the_double_support_truth_closes_and_unloads(half_cycle):
    ds, ss, _ = half_cycle
    np.testing.assert_allclose(
        ds.points_m["trail_met"], np.tile(ds.points_m["trail_met"][0], (len(ds.states), 1)), atol=1e-6
    )  # held on the floor
    assert ds.grf_trail_N[0, 1] > 0.3 * MASS_KG * mt.G_M_S2 and np.abs(ds.grf_trail_N[-1]).max() < 1e-3
    np.testing.assert_allclose(ss.x0, ds.states[-1])  # SS starts where DS ends
    assert np.degrees(np.abs(np.r_[ds.hat_angle_rad, ss.hat_angle_rad])).max() < 0.2


@pytest.fixture(scope="module")
def half_cycle_fit(half_cycle):
    """The Sum fit with the DS ridge and the inverse-dynamics ridge off, its trial processed with RAW
    positions for the joint moments (`window_moments.CUTOFF_HZ` None; with the ridges off the moments
    are not in the objective, so the fit is the same with filtered positions)."""
    import gaitlab.pipeline.kinetics.window_moments as wm

    saved = wm.CUTOFF_HZ
    try:
        wm.CUTOFF_HZ = None
        return fit_files(_subject(half_cycle[2]), settings={"ds_magnitude_sd_Nm": None, **NO_ID_RIDGE})
    finally:
        wm.CUTOFF_HZ = saved


def test_the_sum_model_recovers_both_stages_without_the_ds_ridge(half_cycle, half_cycle_fit):
    """Through fit_subject with the DS ridge off (settings): DS and SS moments < 1 %, cost ~0.
    With the default ridge (node / 100 N·m) the DS moments are biased (measured 88 %; docs/fits.md)."""
    ds, ss, _path = half_cycle
    doc = half_cycle_fit
    assert [p["name"] for p in doc["phases"]] == ["ds", "ss_foot_flat"]
    assert all(o["success"] for o in doc["optimiser"])
    stages = {s["name"]: s for s in doc["solution"]["stages"]}
    # the truth's trailing MET stays on the floor (no toe rise): a free pivot, no MET moment fitted
    assert "trail_met" not in stages["ds"]["joint_names"]
    assert _relative_rms(stages["ds"]["nodes_Nm"], ds.nodes_Nm) < 0.01  # measured 2.7e-4
    assert _relative_rms(stages["ss"]["nodes_Nm"], ss.nodes_Nm) < 0.01  # measured 1.2e-3
    assert doc["cost"]["total"] < 0.05  # measured ~0.012


def _moments(block, name):
    return np.array([np.nan if v is None else v for v in block[name]], float)


def test_experimental_moments_have_the_fits_sign_convention(half_cycle_fit):
    """Physics check of the sign convention: the fit's predicted moments (≈ the simulation's, test
    above) against the trial document's bottom-up inverse dynamics of the same simulation
    (raw positions). Swing leg (zero GRF): equal to < 2 % of each joint's range (measured: hip
    0.05 %, knee 0.2 %, ankle 0.9 %); a flipped sign would miss by ~200 %. Stance leg: the model
    trial's plate COP is a fixed point under mid-foot (pipeline/testing/model_trial.py), which adds one
    unknown moment equally to its ankle, knee and hip, so the COP-free differences knee − ankle
    and hip − knee are compared: < 1 % (measured 0.01 %, 0.02 %). Frames next to toe-off and the
    contacts are left out (np.gradient straddles the acceleration steps there)."""
    doc = half_cycle_fit
    assert "raw positions" in doc["experimental_moments"]
    pred, exp = (
        doc["predicted"]["moments_Nm"],
        {k: v["mean"] for k, v in doc["experimental"]["moments_Nm"].items()},
    )
    phase = doc["predicted"]["phase"]
    ds = [i for i, p in enumerate(phase) if p.startswith("ds")][2:-2]
    ss = [i for i, p in enumerate(phase) if not p.startswith("ds")][2:-2]
    for joint in ("trail_hip", "trail_knee", "trail_ankle"):
        p, e = _moments(pred, joint)[ss], _moments(exp, joint)[ss]
        assert np.isfinite(e).all()
        assert np.abs(e - p).max() < 0.02 * np.ptp(p), joint
    both = ds + ss
    for upper, lower in (("lead_knee", "lead_ankle"), ("lead_hip", "lead_knee")):
        p = (_moments(pred, upper) - _moments(pred, lower))[both]
        e = (_moments(exp, upper) - _moments(exp, lower))[both]
        assert np.abs(e - p).max() < 0.01 * np.ptp(p), (upper, lower)


def test_an_unknown_fit_setting_is_a_clear_error(c3d_path):
    from gaitlab.pipeline.errors import GaitlabError

    with pytest.raises(GaitlabError, match="unknown fit setting"):
        fit_files(_subject(c3d_path), settings={"prior": 1.0})
