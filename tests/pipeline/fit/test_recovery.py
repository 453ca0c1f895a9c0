"""Recovery: simulate Model 5 (foot flat) with known moments and initial state, fit it, get them back."""

from __future__ import annotations

import numpy as np

from gaitlab.pipeline.dynamics import symbolic_chain as sc
from gaitlab.pipeline.dynamics.chain_model import Segment
from gaitlab.pipeline.fit import engine_resim, moment_basis
from gaitlab.pipeline.fit import multiple_shooting as ms
from gaitlab.pipeline.fit import phase_models as pm

SEG = {
    "foot": Segment("foot", 1.16, 0.075, 0, 0.15, 0.006),
    "tibia": Segment("tibia", 3.72, 0.247, 0, 0.435, 0.064),
    "femur": Segment("femur", 8.0, 0.233, 0, 0.41, 0.14),
    "hat": Segment("hat", 54.24, 0.337, 0, 0.9, 10.809),
}
JOINTS = ("lead_ankle", "lead_knee", "lead_hip", "trail_hip", "trail_knee", "trail_ankle")


def _synthetic(prior=None):
    m = pm.model5_foot_flat(SEG, 0.337)
    n = m.n
    th0 = np.radians([8, 15, 0, -15, -40, -80]) - np.array(m.angle_offset_rad)
    om0 = np.radians([-60, -50, 0, -150, -200, -300.0])
    phi_foot = np.radians(58)
    ankle = (-0.15 * np.sin(phi_foot), 0.15 * np.cos(phi_foot))
    sub = ms.SubPhase(
        m,
        np.linspace(0, 0.3, 31),
        ankle,
        fixed_points_m={"lead_met": (0.0, 0.0)},
        fixed_angles_rad={"lead_foot": phi_foot},
    )
    nodes_t = moment_basis.node_times(0, 0.3, 21)
    _, bias = sc.mass_matrix_and_bias(m.chain, list(th0), list(om0), sc.NUMPY)
    hold = np.zeros(n + 1)
    for i in range(n - 1, -1, -1):  # moments that hold the initial pose (α = 0 at t = 0)
        hold[i] = hold[i + 1] - bias[i]
    true_nodes = np.array([hold[:n] + 10 * np.sin(2 * np.pi * t / 0.3 + np.arange(n)) for t in nodes_t])
    stage = ms.Stage("ss", (sub,), JOINTS, nodes_t, prior_sd_Nm=prior)
    x0 = np.r_[th0, om0]
    states = engine_resim.run_stage(stage, x0, true_nodes)[0].states  # the engine makes the data
    vals = [ms.channel_values(sub, list(x[:n]), sc.NUMPY) for x in states]
    targets = {
        k: (np.array([v[k] for v in vals]), np.full(len(vals), 10.0))
        for k in vals[0]
        if k[0] == "joint_centres_mm"
    }
    return stage, states, true_nodes, targets, hold[:n]


def test_recovers_moments_and_initial_state_from_noise_free_joint_centres():
    stage, states, true_nodes, targets, hold = _synthetic()
    rng = np.random.default_rng(0)
    start = states + rng.normal(0, 0.02, states.shape)  # perturbed data-like start
    res = ms.solve_stage(stage, targets, [start], np.tile(hold, (21, 1)))
    assert res.success
    assert res.objective < 1e-12  # cost ~ 0
    rel = np.abs(res.nodes_Nm - true_nodes).max() / np.abs(true_nodes).max()
    assert rel < 0.01  # moments < 1 %
    # the HAT (zero length, CM on its normal) is seen by no joint centre, only through the dynamics:
    # its initial angular velocity is the least determined figure (lifted transcription: 1.4e-6 rad/s
    # when IPOPT meets tol 1e-9 at cost 1.4e-15)
    np.testing.assert_allclose(res.states[0][0], states[0], atol=5e-6)


def test_the_engine_and_the_fits_shooting_intervals_agree():
    """Each interval of the engine's run, shot again by the optimiser's own RK4 transcription (the
    CasADi interval function on the same moment instants) from the engine's state at its start."""
    stage, states, true_nodes, _targets, _hold = _synthetic()
    sub = stage.subphases[0]
    shoot = ms.rk4_interval_function(sub, stage.joint_names, stage.n_sub)
    instants = ms.rk4_instants(sub.time_s, stage.n_sub)
    h = float(sub.time_s[1] - sub.time_s[0]) / stage.n_sub
    for k in range(len(sub.time_s) - 1):
        moments = moment_basis.basis(stage.node_times_s, instants[k]) @ true_nodes  # (2 n_sub + 1, joints)
        shot = np.asarray(shoot(states[k], moments.T, h)).ravel()
        np.testing.assert_allclose(shot, states[k + 1], atol=1e-10)
    again = engine_resim.run_stage(stage, states[0], true_nodes)
    assert np.array_equal(again[0].states, states)  # deterministic, bit for bit


def test_a_bad_start_far_from_the_data_still_converges_with_the_prior():
    stage, states, _true_nodes, targets, _hold = _synthetic(prior=5.0)
    res = ms.solve_stage(stage, targets, [states], np.zeros((21, 6)))
    assert res.success
    # with the weak prior the fit stays essentially perfect in joint centres (mm)
    assert max(np.sqrt(v) * 10.0 for v in res.terms.values()) < 1.0
