"""Models 3–5: phases in sequence, located events, energy and GRF consistency, agreement with the engine."""

import numpy as np
import pytest

from gaitlab.pipeline.dynamics import chain_kinematics as kin
from gaitlab.pipeline.dynamics.moment_splines import MomentSchedule
from gaitlab.pipeline.dynamics.simulation import Status
from gaitlab.pipeline.models.ladder import build, simulate_model
from gaitlab.pipeline.models.reference_moments import reference_moment_nodes


def winter_run(name, dt_s=1e-3, **kwargs):
    model = build(name, **kwargs)
    times, nodes = reference_moment_nodes(model)
    return model, simulate_model(model, moments=MomentSchedule.from_nodes(times, nodes), dt_s=dt_s)


def joint_power_W(sim):
    """Σ_j M_j (θ̇_{j−1} − θ̇_j), θ̇_{−1} = 0 (the ground): the power of all moments on the chain."""
    omega = sim.omega_rad_s
    relative = np.concatenate([np.zeros((omega.shape[0], 1)), omega[:, :-1]], axis=1) - omega
    return np.sum(sim.joint_moments_Nm * relative, axis=1)


@pytest.mark.parametrize("name", ["model3", "model3.1", "model4", "model5"])
def test_winter_moments_run_without_nans_and_report_how_they_end(name):
    model, sim = winter_run(name)
    for array in (sim.theta_rad, sim.omega_rad_s, sim.alpha_rad_s2, sim.grf_N, sim.energy_J):
        assert np.all(np.isfinite(array))
    assert sim.status in (Status.COMPLETED, Status.LEFT_GROUND)
    if sim.status is Status.LEFT_GROUND:  # the open-loop chain is unstable: reported, with the time
        assert sim.events[-1].name == "left_ground"
        # located on the step's Hermite interpolant, then the step redone to that time: zero to the
        # interpolant's accuracy (~1e-6 of bodyweight)
        assert sim.grf_N[-1, 1] == pytest.approx(0.0, abs=1e-5 * 785)
        assert np.all(sim.grf_N[:-1, 1] > 0)
    else:
        assert sim.time_s[-1] == pytest.approx(model.duration_s)


@pytest.mark.parametrize("name", ["model4", "model5"])
def test_energy_changes_by_the_work_of_the_moments(name):
    _, sim = winter_run(name)
    power = joint_power_W(sim)
    work = np.concatenate([[0.0], np.cumsum(0.5 * (power[1:] + power[:-1]) * np.diff(sim.time_s))])
    kinetic_range = np.ptp(sim.energy_J - 0) + 1.0
    assert np.max(np.abs(sim.energy_J - sim.energy_J[0] - work)) < 2e-3 * kinetic_range


def test_grf_is_the_rate_of_change_of_momentum_plus_weight():
    model, sim = winter_run("model5", dt_s=2.5e-4)
    masses = model.chain.arrays().m_kg
    momentum = np.einsum(
        "i,kij->kj", masses, kin.cm_velocities_m_s(model.chain, sim.theta_rad, sim.omega_rad_s)
    )
    rate = np.gradient(momentum, sim.time_s, axis=0)
    expected = rate + np.array([0.0, masses.sum() * model.chain.gravity_m_s2])
    release = sim.events[0].time_s
    away = np.abs(sim.time_s - release) > 2e-3
    away[[0, 1, -2, -1]] = False
    scale = np.max(np.abs(sim.grf_N))
    assert np.max(np.abs(sim.grf_N[away] - expected[away])) < 2e-3 * scale  # finite-difference accuracy


def test_heel_rise_is_located_to_integrator_accuracy_not_to_the_step():
    times = []
    for dt in (1e-3, 5e-4):
        _, sim = winter_run("model4", dt_s=dt)
        assert sim.events[0].name == "heel_rise"
        times.append(sim.events[0].time_s)
    assert abs(times[0] - times[1]) < 1e-7
    assert abs(times[0] / 1e-3 - round(times[0] / 1e-3)) > 1e-3  # not on the grid


def test_cop_walks_up_to_the_pivot_and_the_foot_is_then_free():
    model, sim = winter_run("model4")
    flat = sim.phase_index == 0
    cop = model.cop_from_pivot_m(sim)
    assert np.all(cop[flat][1:] < 0)  # behind the MET while flat
    assert np.all(np.abs(cop[flat]) < model.chain.segments[0].l_m + 0.1)
    assert -0.01 < cop[flat][-1] < 0  # last flat sample next to it
    assert np.all(cop[~flat] == 0.0)
    assert np.array_equal(np.isnan(sim.cop_m["heel_rise"]), ~flat)  # the engine's own: NaN once released
    assert np.all(sim.theta_rad[flat, 0] == sim.theta_rad[0, 0])  # the foot did not move
    assert np.all(sim.joint_moments_Nm[~flat, 0] == 0.0)  # no ground moment after release


def test_model3_1_keeps_its_foot_static_whatever_the_cop():
    _, sim = winter_run("model3.1")
    assert np.ptp(sim.theta_rad[:, 0]) == 0.0
    assert not [e for e in sim.events if e.name == "heel_rise"]


def test_heel_rise_time_matches_an_independent_adaptive_integration():
    """The foot-flat phase integrated by solve_ivp (DOP853, tight) on the engine's constrained
    equations, its event the ground moment reaching zero: the same heel-rise time as the ladder's RK4."""
    from scipy.integrate import solve_ivp

    from gaitlab.pipeline.dynamics.closed_chain import constrained_dynamics

    model = build("model4")
    times, nodes = reference_moment_nodes(model)
    schedule = MomentSchedule.from_nodes(times, nodes * np.asarray(model.free_moments, float))
    ours = simulate_model(model, moments=schedule)
    holds = model.phases[0].holds
    n = model.n

    def solved(t, y):
        return constrained_dynamics(model.chain, y[:n], y[n:], schedule(t), closed=False, holds=holds)

    def rhs(t, y):
        return np.concatenate([y[n:], solved(t, y)[0]])

    def released(t, y):
        return -solved(t, y)[2][0] * holds[0].contact_side  # > 0 while the COP is behind the MET

    released.terminal = True
    y0 = np.concatenate([model.initial_theta_rad, model.initial_omega_rad_s])
    reference = solve_ivp(rhs, (0, 0.36), y0, method="DOP853", rtol=1e-11, atol=1e-12, events=released)
    assert ours.events[0].name == "heel_rise"
    assert ours.events[0].time_s == pytest.approx(reference.t_events[0][0], abs=1e-8)


def test_taylor_scheme_agrees_with_rk4_to_its_order():
    model = build("model5")
    times, nodes = reference_moment_nodes(model)
    schedule = MomentSchedule.from_nodes(times, nodes)
    rk4 = simulate_model(model, moments=schedule, duration_s=0.1)
    taylor = simulate_model(model, moments=schedule, duration_s=0.1, method="taylor")
    assert 1e-7 < np.max(np.abs(rk4.theta_rad - taylor.theta_rad)) < 1e-2


def plausible_run(name):
    from gaitlab.pipeline.models.plausible_moments import plausible_moment_nodes

    model = build(name)
    times, nodes = plausible_moment_nodes(name)
    return model, simulate_model(model, moments=MomentSchedule.from_nodes(times, nodes))


@pytest.mark.parametrize("name", ["model3.1", "model4", "model5"])
def test_fitted_nodes_carry_the_model_through_single_support(name):
    model, sim = plausible_run(name)
    assert sim.status is Status.COMPLETED and sim.time_s[-1] == pytest.approx(0.36)
    body_weight = model.chain.arrays().m_kg.sum() * model.chain.gravity_m_s2
    assert np.all(sim.grf_N[:, 1] > 0.5 * body_weight)
    contract = np.degrees(model.contract_angles_rad(sim.theta_rad))
    hat = model.segment_names.index("hat")
    assert np.max(np.abs(contract[:, hat])) < 10.0  # the HAT stays upright
    tibia = model.segment_names.index("stance_tibia")
    assert contract[-1, tibia] == pytest.approx(-24.5, abs=5.0)  # Winter's tibia at 50 %
    assert np.max(np.abs(sim.joint_moments_Nm[:, 1:])) < 200.0  # physiological sizes
    if name != "model3.1":
        assert [e.name for e in sim.events] == ["heel_rise"]
        assert 0.05 < sim.events[0].time_s < 0.33
    power = joint_power_W(sim)
    work = np.concatenate([[0.0], np.cumsum(0.5 * (power[1:] + power[:-1]) * np.diff(sim.time_s))])
    assert np.max(np.abs(sim.energy_J - sim.energy_J[0] - work)) < 0.05  # J


def test_fitted_nodes_carry_model3_through_single_support_without_leaving_the_ground():
    model, sim = plausible_run("model3")
    assert sim.status is Status.COMPLETED and sim.time_s[-1] == pytest.approx(0.36)
    assert np.all(sim.grf_N[:, 1] > 0)
    assert np.max(np.abs(np.degrees(model.contract_angles_rad(sim.theta_rad))[:, 2])) < 10.0


def test_bilateral_contacts_for_optimisers_run_through_negative_forces():
    model = build("model4")
    times, nodes = reference_moment_nodes(model)
    sim = simulate_model(model, moments=MomentSchedule.from_nodes(times, nodes), stop_when_unloaded=False)
    assert sim.status is Status.COMPLETED and sim.time_s[-1] == pytest.approx(0.36)
    assert np.min(sim.grf_N[:, 1]) < 0 and "left_ground" not in [e.name for e in sim.events]
