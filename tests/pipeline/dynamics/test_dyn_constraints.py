"""Held segments (flat foot, Model 2's upright HAT), located events, and the GRF decomposition."""

from __future__ import annotations

import numpy as np
import pytest
from dyn_chains import MODEL5_OMEGA0, MODEL5_THETA0, model2, model5

from gaitlab.pipeline.dynamics.chain_model import Chain, Segment
from gaitlab.pipeline.dynamics.foot_constraint import flat_foot, upright_by_joint
from gaitlab.pipeline.dynamics.grf import decompose
from gaitlab.pipeline.dynamics.moment_splines import MomentSchedule
from gaitlab.pipeline.dynamics.open_chain import bias, mass_matrix
from gaitlab.pipeline.dynamics.simulation import AngleEvent, Status, simulate

PLANTARFLEXION = MomentSchedule.from_nodes([0.0, 0.2], [[0.0] * 7, [0.0, -300.0, 0.0, 0.0, 0.0, 0.0, 0.0]])


def heel_rise(dt_s: float, method: str = "rk4"):
    chain = model5()
    hold = flat_foot(chain, MODEL5_THETA0)
    return (
        chain,
        hold,
        simulate(
            chain,
            MODEL5_THETA0,
            MODEL5_OMEGA0,
            PLANTARFLEXION,
            0.2,
            dt_s,
            method=method,
            holds=[hold],
            stop_when_unloaded=False,
        ),
    )


def test_flat_foot_is_held_until_the_cop_reaches_the_pivot():
    _chain, hold, sim = heel_rise(1e-3)
    assert hold.contact_side == -1.0  # the heel rests behind the metatarsal heads
    assert sim.status is Status.COMPLETED
    (event,) = sim.events
    assert event.name == "heel_rise" and 0.02 < event.time_s < 0.1
    held = sim.time_s <= event.time_s
    assert np.all(sim.theta_rad[held, 0] == MODEL5_THETA0[0])
    assert np.all(sim.omega_rad_s[held, 0] == 0.0)
    cop = sim.cop_m[hold.name]
    assert np.all(cop[held] < 0) and np.all(np.diff(cop[held]) > 0)  # moving forward to the pivot
    assert np.all(np.isnan(cop[~held]))
    assert sim.theta_rad[-1, 0] < MODEL5_THETA0[0] - 0.1  # then the heel rises
    # the ground moment is what holds the foot: it sits in the joint-1 column while held, then is 0
    assert np.all(sim.joint_moments_Nm[held][:-1, 0] > 0) and np.all(sim.joint_moments_Nm[~held, 0] == 0)


def test_release_is_located_to_integrator_accuracy_not_to_the_step():
    times = [heel_rise(dt)[2].events[0].time_s for dt in (1e-3, 5e-4, 2.5e-4)]
    assert abs(times[0] - times[2]) < 1e-8  # RK4: far below the 1 ms step
    assert (times[0] * 1e3) % 1.0 > 1e-6  # and not on the grid
    taylor = [heel_rise(dt, "taylor")[2].events[0].time_s for dt in (1e-3, 5e-4)]
    assert abs(taylor[0] - times[2]) < 1e-4 and abs(taylor[1] - times[2]) < abs(taylor[0] - times[2])


def test_model2_hat_held_upright_by_the_hip_moment():
    chain = model2()
    theta0, omega0 = np.array([0.3, 0.0]), np.array([-1.2, 0.0])
    sim = simulate(chain, theta0, omega0, None, 0.6, 1e-3, holds=[upright_by_joint(1)])
    assert sim.ok and np.all(sim.theta_rad[:, 1] == 0.0)
    # thesis Eq. 3.33: M gives θ̈_2 = 0, i.e. b11 α1 − M = c1, b21 α1 + M = c2
    for k in (0, 150, 300, len(sim.time_s) - 1):
        B, C = mass_matrix(chain, sim.theta_rad[k]), bias(chain, sim.theta_rad[k], sim.omega_rad_s[k], [0, 0])
        alpha1 = (C[0] + C[1]) / (B[0, 0] + B[1, 0])
        assert sim.alpha_rad_s2[k, 0] == pytest.approx(alpha1, rel=1e-9)
        assert sim.joint_moments_Nm[k, 1] == pytest.approx(C[1] - B[1, 0] * alpha1, rel=1e-9, abs=1e-9)


def test_angle_event_ends_the_run_at_the_crossing():
    chain = model2()
    event = AngleEvent("leg_vertical", segment=0, value_rad=0.0, direction=-1)
    sim = simulate(
        chain, [0.3, 0.0], [-1.2, 0.0], None, 1.0, 1e-3, holds=[upright_by_joint(1)], events=[event]
    )
    assert sim.status is Status.STOPPED_AT_EVENT and sim.events[-1].name == "leg_vertical"
    assert abs(sim.theta_rad[-1, 0]) < 1e-9 and sim.time_s[-1] == sim.events[-1].time_s


def model1_single_segment() -> tuple[Chain, float, float, float]:
    """Model 1 (thesis Eqs 3.2–3.4): Table 3.1's two masses as one segment."""
    m1, d1, l1, I1, m2 = 12.88, 0.53, 0.95, 1.25, 67.12
    m = m1 + m2
    d_t = (m1 * d1 + m2 * l1) / m
    inertia = I1 + m1 * (d_t - d1) ** 2 + m2 * (l1 - d_t) ** 2
    return Chain((Segment("ip", m, d_t, 0.0, l1, inertia),)), m, d_t, inertia


def test_model1_grf_decomposition_matches_thesis_eqs_3_46_to_3_49():
    chain, m, d, inertia = model1_single_segment()
    g = chain.gravity_m_s2
    theta = np.linspace(-0.35, 0.35, 9)[:, None]
    omega = np.linspace(-1.8, -1.2, 9)[:, None]
    parts = decompose(chain, theta, omega, np.zeros_like(theta))
    th, w = theta[:, 0], omega[:, 0]
    ratio = m * d**2 / (m * d**2 + inertia)
    assert np.allclose(parts.gravitational_N[:, 0], -g * m * ratio * np.cos(th) * np.sin(th), atol=1e-9)
    assert np.allclose(parts.gravitational_N[:, 1], m * g - g * m * ratio * np.sin(th) ** 2, atol=1e-9)
    assert np.allclose(parts.centripetal_N[:, 0], m * w**2 * d * np.sin(th), atol=1e-9)
    assert np.allclose(parts.centripetal_N[:, 1], -m * w**2 * d * np.cos(th), atol=1e-9)
    assert np.allclose(parts.muscular_N, 0.0)
    assert np.all(parts.total_N[:, 1] < m * g)  # always below bodyweight (thesis §3.7)


def test_decomposition_parts_add_up_with_muscles_and_holds():
    chain = model2()
    sim = simulate(chain, [0.3, 0.0], [-1.2, 0.0], None, 0.5, 1e-3, holds=[upright_by_joint(1)])
    as_muscle = decompose(chain, sim.theta_rad, sim.omega_rad_s, sim.joint_moments_Nm)
    assert np.allclose(as_muscle.total_N, sim.grf_N, atol=1e-8)
    assert np.max(np.abs(as_muscle.muscular_N)) > 1.0  # the hip moment supports the HAT (Eq. 3.61)
    as_constraint = decompose(
        chain, sim.theta_rad, sim.omega_rad_s, np.zeros_like(sim.theta_rad), holds=[upright_by_joint(1)]
    )
    assert np.allclose(as_constraint.total_N, sim.grf_N, atol=1e-8)
    assert np.allclose(as_constraint.muscular_N, 0.0)


def double_support_like() -> tuple[Chain, np.ndarray]:
    """Lead leg, trailing leg and a massless trailing toe whose tip is pinned (DS model, §5.3)."""
    segments = (
        Segment("lead_shank", 4.0, 0.25, 0.0, 0.45, 0.06),
        Segment("lead_thigh", 8.0, 0.2, 0.0, 0.42, 0.14),
        Segment("trail_thigh", 8.0, 0.22, 0.0, 0.42, 0.14),
        Segment("trail_shank", 4.0, 0.2, 0.0, 0.45, 0.06),
        Segment("trail_toe", 0.0, 0.0, 0.0, 0.05, 0.0),
    )
    return Chain(segments), np.array([0.3, 0.2, np.pi - 0.1, np.pi - 0.6, -np.pi / 2])


def test_closed_chain_with_a_held_massless_toe_until_toe_rise():
    from gaitlab.pipeline.dynamics.closed_chain import loop_closure_error_m, make_loop
    from gaitlab.pipeline.dynamics.energy import joint_power_W
    from gaitlab.pipeline.dynamics.foot_constraint import flat_toe_at_far_end

    chain, theta0 = double_support_like()
    hold = flat_toe_at_far_end(chain, theta0)
    assert hold.joint == chain.n and hold.contact_side == -1.0  # the toe lies behind its pinned tip
    loop = make_loop(chain, theta0, dependent=(2, 3))
    # no MET moment: the massless toe is a two-force member, so the COP is at the MET head
    still = simulate(chain, theta0, np.zeros(5), None, 0.05, 1e-3, constraint=loop, holds=[hold])
    assert np.allclose(still.cop_m[hold.name], -0.05, atol=1e-9)
    met = MomentSchedule.from_nodes([0.0, 0.3], [[0.0] * 5, [0.0, 0.0, 0.0, 0.0, 20.0]])
    sim = simulate(
        chain, theta0, np.zeros(5), met, 0.3, 1e-3, constraint=loop, holds=[hold], stop_when_unloaded=False
    )
    assert sim.status is Status.COMPLETED and [e.name for e in sim.events] == ["toe_rise"]
    rise = sim.events[0].time_s
    held = sim.time_s <= rise
    assert np.all(sim.theta_rad[held, 4] == theta0[4]) and sim.theta_rad[-1, 4] != theta0[4]
    assert np.all(np.diff(sim.cop_m[hold.name][held]) > 0)  # COP travels from MET to the tip
    assert loop_closure_error_m(chain, sim.theta_rad, loop.end_m).max() < 1e-9
    # the multipliers against a direct solve of the bordered system at a held sample (Eq. 5.4)
    k = int(np.flatnonzero(held)[-2])
    B, C = (
        mass_matrix(chain, sim.theta_rad[k]),
        bias(chain, sim.theta_rad[k], sim.omega_rad_s[k], sim.joint_moments_Nm[k]),
    )
    s, c, l_m = np.sin(sim.theta_rad[k]), np.cos(sim.theta_rad[k]), chain.arrays().l_m
    J = np.stack([-l_m * c, -l_m * s])
    K = np.zeros((8, 8))
    K[:5, :5], K[:5, 5:7], K[5:7, :5], K[4, 7], K[7, 4] = B, -J.T, J, -1.0, 1.0
    rhs = np.concatenate(
        [C, [np.sum(-l_m * s * sim.omega_rad_s[k] ** 2), np.sum(l_m * c * sim.omega_rad_s[k] ** 2)], [0.0]]
    )
    solution = np.linalg.solve(K, rhs)
    assert np.allclose(solution[:5], sim.alpha_rad_s2[k], atol=1e-8)
    assert np.allclose(solution[5:7], sim.grf_trail_N[k], atol=1e-8)
    assert solution[7] == pytest.approx(sim.end_moment_Nm[k], abs=1e-8)
    # workless constraints: the energy changes by the joint moments' work only (up to 0.2 s: later the
    # released massless toe whips round at ~500 rad/s and 1 ms steps are no longer accurate)
    power = joint_power_W(sim.theta_rad, sim.omega_rad_s, sim.joint_moments_Nm)
    work = np.concatenate([[0.0], np.cumsum(0.5 * (power[1:] + power[:-1]) * 1e-3)])
    early = sim.time_s <= 0.2
    assert np.max(np.abs(work[early])) > 1.0
    assert np.max(np.abs((sim.energy_J - sim.energy_J[0] - work)[early])) < 1e-3 * np.max(np.abs(work[early]))
