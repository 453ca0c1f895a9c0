"""Physics checks of forward simulations: energy, Newton's GRF, inverse dynamics, closed loops, order."""

from __future__ import annotations

import numpy as np
import pytest
from dyn_chains import FOUR_BAR_THETA0, MODEL5_OMEGA0, MODEL5_THETA0, four_bar, model3, model5

from gaitlab.pipeline.dynamics.chain_kinematics import cm_positions_m, end_point_velocity_m_s
from gaitlab.pipeline.dynamics.closed_chain import loop_closure_error_m
from gaitlab.pipeline.dynamics.energy import joint_power_W, kinetic_energy_J, total_energy_J
from gaitlab.pipeline.dynamics.grf import ground_reaction_N
from gaitlab.pipeline.dynamics.inverse_dynamics import joint_moments_Nm
from gaitlab.pipeline.dynamics.moment_splines import MomentSchedule
from gaitlab.pipeline.dynamics.simulation import Status, simulate


def spline_moments(n: int, duration_s: float, seed: int, scale_Nm: float = 30.0) -> MomentSchedule:
    rng = np.random.default_rng(seed)
    times = np.linspace(0.0, duration_s, 7)
    return MomentSchedule.from_nodes(times, rng.uniform(-scale_Nm, scale_Nm, (7, n)))


def test_unactuated_chain_conserves_energy_rk4_1ms():
    chain = model3()
    sim = simulate(chain, [0.2, 0.4, -0.1], [-1.0, -2.0, 1.0], None, 1.0, 1e-3, stop_when_unloaded=False)
    assert sim.status is Status.COMPLETED and sim.time_s[-1] == pytest.approx(1.0)
    kinetic = kinetic_energy_J(chain, sim.theta_rad, sim.omega_rad_s)
    drift = np.max(np.abs(sim.energy_J - sim.energy_J[0]))
    assert np.ptp(kinetic) > 100.0  # the chain really moves (it falls and swings)
    assert drift < 1e-3 * np.ptp(kinetic)
    # the compiled energy equals the vectorised NumPy one
    assert np.allclose(sim.energy_J, total_energy_J(chain, sim.theta_rad, sim.omega_rad_s), atol=1e-9)


def test_grf_equals_newton_on_the_trajectories():
    chain = model5()
    moments = spline_moments(chain.n, 0.2, seed=3, scale_Nm=20.0)
    sim = simulate(chain, MODEL5_THETA0, MODEL5_OMEGA0, moments, 0.2, 1e-3, stop_when_unloaded=False)
    assert sim.ok
    cms = cm_positions_m(chain, sim.theta_rad)  # (k, n, 2)
    acc = (cms[2:] - 2 * cms[1:-1] + cms[:-2]) / 1e-3**2  # finite differences
    m = chain.arrays().m_kg
    newton = np.sum(m[None, :, None] * acc, axis=1) + np.array([0.0, m.sum() * chain.gravity_m_s2])
    bodyweight = m.sum() * chain.gravity_m_s2
    assert np.max(np.abs(sim.grf_N[1:-1] - newton)) < 2e-3 * bodyweight
    assert np.allclose(
        sim.grf_N, ground_reaction_N(chain, sim.theta_rad, sim.omega_rad_s, sim.alpha_rad_s2), atol=1e-8
    )


def test_inverse_dynamics_returns_the_applied_moments():
    chain = model5()
    moments = spline_moments(chain.n, 0.3, seed=4, scale_Nm=40.0)
    sim = simulate(chain, MODEL5_THETA0, MODEL5_OMEGA0, moments, 0.3, 1e-3, stop_when_unloaded=False)
    recovered = joint_moments_Nm(chain, sim.theta_rad, sim.omega_rad_s, sim.alpha_rad_s2)
    scale = np.max(np.abs(sim.joint_moments_Nm))
    assert np.max(np.abs(recovered - sim.joint_moments_Nm)) < 1e-6 * scale
    # bottom-up, the gait-lab way: the GRF at a centre of pressure that carries the pivot moment M_1
    cop = np.stack([-sim.joint_moments_Nm[:, 0] / sim.grf_N[:, 1], np.zeros(sim.time_s.shape)], axis=1)
    bottom_up = joint_moments_Nm(
        chain, sim.theta_rad, sim.omega_rad_s, sim.alpha_rad_s2, grf_N=sim.grf_N, cop=cop
    )
    assert np.max(np.abs(bottom_up - sim.joint_moments_Nm)) < 1e-6 * scale


def test_closed_chain_stays_closed_and_its_constraint_does_no_work():
    chain = four_bar()
    sim = simulate(
        chain,
        FOUR_BAR_THETA0,
        [-1.0, -0.5, 0.0, 0.0],
        None,
        0.5,
        1e-3,
        constraint="closed",
        stop_when_unloaded=False,
    )
    assert sim.status is Status.COMPLETED
    closure = loop_closure_error_m(chain, sim.theta_rad, sim.loop.end_m)
    assert closure.max() < 1e-9
    assert np.max(np.abs(end_point_velocity_m_s(chain, sim.theta_rad, sim.omega_rad_s))) < 1e-9
    kinetic = kinetic_energy_J(chain, sim.theta_rad, sim.omega_rad_s)
    assert np.ptp(kinetic) > 1.0
    assert np.max(np.abs(sim.energy_J - sim.energy_J[0])) < 1e-3 * np.ptp(kinetic)


def test_closed_chain_energy_changes_by_the_work_of_the_joint_moments():
    chain = four_bar()
    moments = spline_moments(chain.n, 0.5, seed=7, scale_Nm=15.0)
    sim = simulate(
        chain,
        FOUR_BAR_THETA0,
        [-0.5, 0.0, 0.0, 0.0],
        moments,
        0.5,
        1e-3,
        constraint="closed",
        stop_when_unloaded=False,
    )
    assert sim.ok
    power = joint_power_W(sim.theta_rad, sim.omega_rad_s, sim.joint_moments_Nm)
    work = np.concatenate([[0.0], np.cumsum(0.5 * (power[1:] + power[:-1]) * 1e-3)])
    change = sim.energy_J - sim.energy_J[0]
    assert np.max(np.abs(work)) > 1.0
    assert np.max(np.abs(change - work)) < 1e-3 * np.max(np.abs(work))
    # the multipliers are the ground force on the far end: inverse dynamics with it closes the balance
    recovered = joint_moments_Nm(
        chain, sim.theta_rad, sim.omega_rad_s, sim.alpha_rad_s2, end_force_N=sim.grf_trail_N
    )
    assert np.max(np.abs(recovered - sim.joint_moments_Nm)) < 1e-6 * np.max(np.abs(sim.joint_moments_Nm))
    assert np.allclose(sim.grf_lead_N + sim.grf_trail_N, sim.grf_N)


def _max_error(chain, method, dt, reference, theta0, omega0, moments, duration):
    sim = simulate(chain, theta0, omega0, moments, duration, dt, method=method, stop_when_unloaded=False)
    stride = int(round(dt / 2.5e-4))
    return np.max(np.abs(sim.theta_rad - reference.theta_rad[::stride]))


def test_taylor_scheme_is_second_order_and_rk4_fourth():
    chain = model3()
    theta0, omega0 = np.array([0.25, 0.2, -0.05]), np.array([-1.2, -1.0, 0.3])
    moments = spline_moments(chain.n, 0.36, seed=6, scale_Nm=15.0)
    reference = simulate(chain, theta0, omega0, moments, 0.36, 2.5e-4, stop_when_unloaded=False)
    taylor = [
        _max_error(chain, "taylor", dt, reference, theta0, omega0, moments, 0.36) for dt in (2e-3, 1e-3)
    ]
    rk4 = [_max_error(chain, "rk4", dt, reference, theta0, omega0, moments, 0.36) for dt in (2e-3, 1e-3)]
    assert 3.0 < taylor[0] / taylor[1] < 5.5  # O(dt²)
    assert 12.0 < rk4[0] / rk4[1] < 20.0  # O(dt⁴) (the reference's own error is ~1/256)
    assert taylor[1] < 2e-3  # Taylor at 1 ms agrees with RK4 to its order
