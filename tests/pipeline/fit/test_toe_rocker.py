"""The DS model's trailing toe (thesis §5.3): the held MET a free pivot while the toe is flat (Phases 1–2),
the toe rocker with the trailing-metatarsal moment after toe rise (Phase 3)."""
from __future__ import annotations

import numpy as np
import pytest

from pipeline.dynamics.chain_model import Chain, Segment
from pipeline.dynamics.closed_chain import close_loop, make_loop
from pipeline.dynamics.moment_splines import MomentSchedule
from pipeline.dynamics.simulation import simulate
from pipeline.fit import phase_models as pm
from pipeline.fit import symbolic_chain as sc
from pipeline.fit import sum_model
from pipeline.fit.engine_resim import chain_of

RNG = np.random.default_rng(7)


def _closed_state(chain: Chain, theta, dependent=None):
    theta = np.asarray(theta, float)
    loop = make_loop(chain, theta, dependent=dependent)
    f = np.array(sc.end_constraint_jacobian(sc.ChainParams.from_chain(chain), list(theta), sc.NUMPY))
    omega = np.linalg.svd(f)[2][2:].T @ RNG.uniform(-2, 2, chain.n - 2)   # the end stays still
    return close_loop(chain, theta, omega, loop)


def _segments():
    from pipeline.anthropometry import segment_parameters
    return segment_parameters(1.75, 70.0)


def test_toe_rocker_chain_agrees_with_the_engine_and_balances_the_massless_toe():
    seg = _segments()
    model = pm.double_support_toe_rocker(seg, 0.33, 0.045)
    chain, p = chain_of(pm_sub(model)), model.params
    # a push-off pose: lead leg upright, trailing leg behind, foot steep, toe forward-down to the tip
    th, om = _closed_state(chain, [0.05, 0.1, np.pi / 2, np.pi - 0.35, np.pi - 0.6, np.pi + 0.6, np.pi + 2.1],
                           dependent=(4, 5))
    moments = RNG.uniform(-60, 60, 7)
    alpha, lam = sc.forward_dynamics_closed(p, list(th), list(om), list(moments), sc.NUMPY)
    sim = simulate(chain, th, om, MomentSchedule.from_nodes([0.0, 1.0], np.vstack([moments, moments])),
                   0.001, 0.001, constraint=make_loop(chain, th, dependent=(4, 5)), stop_when_unloaded=False)
    np.testing.assert_allclose(sim.alpha_rad_s2[0], alpha, rtol=1e-7, atol=1e-7)
    np.testing.assert_allclose(sim.grf_trail_N[0], lam, rtol=1e-7, atol=1e-7)
    # the toe has no mass: the force the floor puts on its tip has a moment about the MET equal to the
    # MET joint moment (chain joint 7 turns the toe clockwise): (tip − MET) × λ = M_7
    tip_minus_met = np.array([-np.sin(th[6]), np.cos(th[6])]) * 0.045
    assert tip_minus_met[0] * lam[1] - tip_minus_met[1] * lam[0] == pytest.approx(moments[6], rel=1e-9, abs=1e-9)


def pm_sub(model):
    from pipeline.fit.multiple_shooting import SubPhase
    return SubPhase(model, np.array([0.0, 0.01]), (0.0, 0.0))


def test_the_trailing_metatarsal_moment_acts_in_phase_three_only():
    seg = _segments()
    flat = pm.double_support(seg, 0.33)
    toe = pm.double_support_toe_rocker(seg, 0.33, 0.045)
    assert "trail_met" not in flat.joint_names and len(flat.joint_names) == flat.n       # held MET: free
    assert toe.joint_names[-1] == "trail_met" and len(toe.joint_names) == toe.n          # the MET joint
    assert toe.params.m_kg[-1] == 0.0 and toe.segment_names[-1] == "trail_toe"


@pytest.fixture(scope="module")
def pig_targets():
    from pipeline.fit import subject_fit as sf
    from pipeline.fit_document import SubjectDocument
    from data_paths import real_trial_path
    subj = {"schema": "gaitlab.subject.v1", "id": "pig", "height_m": 1.76, "mass_kg": 74.0,
            "static": str(real_trial_path("PiG_Calibration3_FF.c3d")),
            "trials": [str(real_trial_path("PiG_Motion3_FF.c3d"))]}
    _, t, segs, hat_m, _, _ = sf._prepare(subj, SubjectDocument.model_validate(subj), lambda f, m: None)
    return t, segs, hat_m


def test_toe_rise_and_toe_length_come_from_the_trailing_met_path(pig_targets):
    t, segs, hat_m = pig_targets
    stage = sum_model.ds_stage(t, segs, hat_m, sum_model.FitSettings(body_weight_N=74.0 * 9.81))
    names = [s.model.name for s in stage.subphases]
    assert names == ["ds_heel_rocker", "ds_heel_toe_rocker", "ds_toe_rocker"]
    toe_sub = stage.subphases[-1]
    length = toe_sub.model.params.l_m[-1]
    assert 0.03 <= length <= 0.06                      # MET marker → toe tip, fitted (46 mm)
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
    stage = sum_model.ds_stage(t, segs, hat_m, sum_model.FitSettings(body_weight_N=74.0 * 9.81, toe_rocker=False))
    assert [s.model.name for s in stage.subphases] == ["ds_heel_rocker", "ds"]
    assert stage.joint_names[-1] == "trail_met"
