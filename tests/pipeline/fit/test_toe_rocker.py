"""The DS model's trailing toe (thesis §5.3): the held MET a free pivot while the toe is flat (Phases 1–2),
the toe rocker with the trailing-metatarsal moment after toe rise (Phase 3)."""

from __future__ import annotations

import numpy as np
import pytest

from gaitlab.pipeline.dynamics import symbolic_chain as sc
from gaitlab.pipeline.dynamics.chain_model import Chain
from gaitlab.pipeline.dynamics.closed_chain import close_loop, make_loop
from gaitlab.pipeline.dynamics.moment_splines import MomentSchedule
from gaitlab.pipeline.dynamics.simulation import simulate
from gaitlab.pipeline.fit import phase_models as pm
from gaitlab.pipeline.fit import sum_model

RNG = np.random.default_rng(7)


def _closed_state(chain: Chain, theta, dependent=None):
    theta = np.asarray(theta, float)
    loop = make_loop(chain, theta, dependent=dependent)
    f = np.array(sc.end_constraint_jacobian(chain, list(theta), sc.NUMPY))
    omega = np.linalg.svd(f)[2][2:].T @ RNG.uniform(-2, 2, chain.n - 2)  # the end stays still
    return close_loop(chain, theta, omega, loop)


def _segments():
    from gaitlab.pipeline.body.anthropometry import segment_parameters

    return segment_parameters(1.75, 70.0)


def test_toe_rocker_chain_agrees_with_the_engine_and_balances_the_massless_toe():
    seg = _segments()
    model = pm.double_support_toe_rocker(seg, 0.33, 0.045)
    chain, p = model.chain, model.chain
    # a push-off pose: lead leg upright, trailing leg behind, foot steep, toe forward-down to the tip
    th, om = _closed_state(
        chain, [0.05, 0.1, np.pi / 2, np.pi - 0.35, np.pi - 0.6, np.pi + 0.6, np.pi + 2.1], dependent=(4, 5)
    )
    moments = RNG.uniform(-60, 60, 7)
    alpha, lam = sc.forward_dynamics_closed(p, list(th), list(om), list(moments), sc.NUMPY)
    sim = simulate(
        chain,
        th,
        om,
        MomentSchedule.from_nodes([0.0, 1.0], np.vstack([moments, moments])),
        0.001,
        0.001,
        constraint=make_loop(chain, th, dependent=(4, 5)),
        stop_when_unloaded=False,
    )
    np.testing.assert_allclose(sim.alpha_rad_s2[0], alpha, rtol=1e-7, atol=1e-7)
    np.testing.assert_allclose(sim.grf_trail_N[0], lam, rtol=1e-7, atol=1e-7)
    # the toe has no mass: the force the floor puts on its tip has a moment about the MET equal to the
    # MET joint moment (chain joint 7 turns the toe clockwise): (tip − MET) × λ = M_7
    tip_minus_met = np.array([-np.sin(th[6]), np.cos(th[6])]) * 0.045
    assert tip_minus_met[0] * lam[1] - tip_minus_met[1] * lam[0] == pytest.approx(
        moments[6], rel=1e-9, abs=1e-9
    )


def test_the_trailing_metatarsal_moment_acts_in_phase_three_only():
    seg = _segments()
    flat = pm.double_support(seg, 0.33)
    toe = pm.double_support_toe_rocker(seg, 0.33, 0.045)
    assert "trail_met" not in flat.joint_names and len(flat.joint_names) == flat.n  # held MET: free
    assert toe.joint_names[-1] == "trail_met" and len(toe.joint_names) == toe.n  # the MET joint
    assert toe.chain.m_kg[-1] == 0.0 and toe.segment_names[-1] == "trail_toe"


@pytest.fixture(scope="module")
def pig_targets():
    from data_paths import real_trial_path

    subj = {
        "schema": "gaitlab.subject.v1",
        "id": "pig",
        "height_m": 1.76,
        "mass_kg": 74.0,
        "static": str(real_trial_path("PiG_Calibration3_FF.c3d")),
        "trials": [str(real_trial_path("PiG_Motion3_FF.c3d"))],
    }
    return _targets(subj)


def test_toe_rise_and_toe_length_come_from_the_trailing_met_path(pig_targets):
    t, segs, hat_m = pig_targets
    stage = sum_model.ds_stage(t, segs, hat_m, sum_model.FitSettings(body_weight_N=74.0 * 9.81))
    names = [s.model.name for s in stage.subphases]
    assert names == ["ds_heel_rocker", "ds_heel_toe_rocker", "ds_toe_rocker"]
    toe_sub = stage.subphases[-1]
    length = toe_sub.model.chain.l_m[-1]
    assert 0.03 <= length <= 0.06  # MET marker → toe tip, fitted (46 mm)
    assert toe_sub.closure_m[1] == pytest.approx(0.0)  # the tip on the floor
    # before toe rise the MET is held where it was measured; after it, it has moved > 3 mm
    after_rise = np.r_[stage.subphases[1].time_s, toe_sub.time_s[1:]]
    idx = np.searchsorted(t.time_s, after_rise - 1e-9)
    met = np.stack([t.mean[("joint_centres_mm", "trail_met", c)][idx] for c in "xy"], 1) / 1000.0
    held = np.asarray(stage.subphases[0].closure_m)
    assert np.linalg.norm(met[1:] - held, axis=1).min() > 0.002
    # the tip is `length` from the held MET, and the MET's path after rise stays near that circle
    tip = np.asarray(toe_sub.closure_m)
    assert np.linalg.norm(tip - held) == pytest.approx(length, rel=1e-9)
    assert np.sqrt(np.mean((np.linalg.norm(met - tip, axis=1) - length) ** 2)) < 0.004


def test_without_the_toe_rocker_the_met_is_held_through_double_support(pig_targets):
    t, segs, hat_m = pig_targets
    stage = sum_model.ds_stage(
        t, segs, hat_m, sum_model.FitSettings(body_weight_N=74.0 * 9.81, toe_rocker=False)
    )
    assert [s.model.name for s in stage.subphases] == ["ds_heel_rocker", "ds"]
    assert "trail_met" not in stage.joint_names  # a free pivot throughout: no moment to fit


def _targets(subj):
    from gaitlab.pipeline.documents.fit import subject_document
    from gaitlab.pipeline.fit import subject_fit as sf
    from gaitlab.pipeline.process_subject import process_subject

    subject = subject_document(subj)
    _, t, segs, hat_m, _ = sf.prepare(subject, process_subject(subject))
    return t, segs, hat_m


@pytest.fixture(scope="module")
def walk_targets():
    from data_paths import real_trial_path

    return _targets(
        {
            "schema": "gaitlab.subject.v1",
            "id": "walk",
            "height_m": 1.639,
            "mass_kg": 73.4,
            "trials": [str(real_trial_path("walk.c3d"))],
        }
    )


def test_the_toe_start_guess_is_continuous_where_the_met_turns_over_the_tip(walk_targets):
    """walk.c3d's trailing MET runs forward past the toe's tip before toe-off (the toe link turns
    through vertical); the start guess must not jump by 2π there: with that jump (session 2) the
    first shooting gap was 1.4e5 and IPOPT stopped after 300 iterations, the fit fell back."""
    t, segs, hat_m = walk_targets
    cfg = sum_model.FitSettings(body_weight_N=73.4 * 9.81)
    stage = sum_model.ds_stage(t, segs, hat_m, cfg)
    assert [s.model.name for s in stage.subphases] == ["ds", "ds_toe_rocker"]
    toe_sub = stage.subphases[-1]
    k = toe_sub.model.segment_names.index("trail_toe")
    guess = sum_model.initial_states(stage, t)[-1][:, k] + toe_sub.model.angle_offset_rad[k]
    met_x = t.mean[("joint_centres_mm", "trail_met", "x")][np.searchsorted(t.time_s, toe_sub.time_s - 1e-9)]
    assert met_x.max() / 1000.0 > toe_sub.closure_m[0]  # the MET does pass the tip
    assert np.abs(np.diff(guess)).max() < 0.5  # rad per frame: no 2π jump
    flat = stage.subphases[0].fixed_angles_rad["trail_toe"]
    assert abs(guess[0] - flat) < 0.5  # the flat toe's branch
    res = sum_model.fit_stage(stage, t, cfg)
    assert res.success and res.iterations < 100


def test_qualisys_heel_rocker_under_the_ankle_is_used():
    """Qualisys.c3d's least-moving foot point in early DS is 4 mm ahead of the ankle along the foot
    and 12 cm below its ankle→MET line: a heel rocker under the ankle, not one behind it."""
    from data_paths import real_trial_path

    t, segs, _ = _targets(
        {
            "schema": "gaitlab.subject.v1",
            "id": "qual",
            "height_m": 1.70,
            "mass_kg": 63.07,
            "trials": [str(real_trial_path("Qualisys.c3d"))],
        }
    )
    foot = sum_model.lead_foot(t, segs)
    assert foot.rocker_m is not None and 0.0 < foot.rocker_along_m <= sum_model.ROCKER_AHEAD_MAX_M
    assert foot.rocker_m[1] < 0.0 < foot.ankle_m[1]  # the rocker's centre below the floor line


def test_a_trial_without_a_hat_cm_holds_the_hat_upright():
    from gaitlab.pipeline.fit import targets as tg
    from gaitlab.pipeline.process import process_trial

    from data_paths import real_trial_path

    doc = process_trial(real_trial_path("Qualisys.c3d"))  # no height: no HAT CM
    t = tg.from_documents(doc)
    assert not sum_model.has_hat_cm(t)
    segs = _segments()
    stage = sum_model.ss_stage(t, segs, 0.33, sum_model.FitSettings(body_weight_N=63.0 * 9.81))
    tracked = sum_model.tracked_targets(stage, t, ("joint_centres_mm", "grf_percent_bw"))
    mean, sd = tracked[("segment_angles_deg", "hat", "")]
    assert np.all(mean == sum_model.UPRIGHT_HAT_DEG[0]) and np.all(sd == sum_model.UPRIGHT_HAT_DEG[1])
    res = sum_model.fit_stage(stage, t, sum_model.FitSettings(body_weight_N=63.0 * 9.81))
    phi = np.degrees(
        np.concatenate(
            [
                x[:, sub.model.segment_names.index("hat")]
                + sub.model.angle_offset_rad[sub.model.segment_names.index("hat")]
                for sub, x in zip(stage.subphases, res.states, strict=True)
            ]
        )
    )
    assert res.success and np.abs(phi).max() < 15.0
