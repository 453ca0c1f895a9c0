"""The double-support model: closed chain kept closed, contact forces, phases ds1 → ds2 → ds3."""

import numpy as np
import pytest

from gaitlab.pipeline.dynamics import chain_kinematics as kin
from gaitlab.pipeline.dynamics.closed_chain import loop_closure_error_m
from gaitlab.pipeline.dynamics.moment_splines import MomentSchedule
from gaitlab.pipeline.dynamics.open_chain import mass_matrix
from gaitlab.pipeline.dynamics.simulation import Status
from gaitlab.pipeline.models.ladder import build, simulate_model

TOE_RAMP_NM = (0.0, 0.0, 0.0, 0.0, 3.0, 6.0)  # trailing-metatarsal moment nodes over 0.09 s


@pytest.fixture(scope="module")
def ds_run():
    """Zero moments but a trailing-MET ramp: the body is not supported (after the lead foot lands the
    ground would have to pull, see test_unsupported_body_leaves_the_ground_at_foot_flat), so the
    contacts are kept bilateral to show the mechanics of the three phases."""
    model = build("ds")
    nodes = np.zeros((6, model.n))
    nodes[:, 7] = TOE_RAMP_NM
    schedule = MomentSchedule.from_nodes(np.linspace(0, 0.09, 6), nodes)
    return model, simulate_model(model, moments=schedule, stop_when_unloaded=False)


def test_initial_state_closes_the_loop_on_the_floor():
    model = build("ds")
    joints = kin.joint_positions_m(model.chain, np.array(model.initial_theta_rad))[0]
    assert joints[0] == pytest.approx([0.0, 0.0])
    assert joints[7][1] == pytest.approx(0.0, abs=1e-12)  # trailing MET on the floor
    assert joints[8][1] == pytest.approx(0.0, abs=1e-12)  # flat toe: tip on the floor too
    velocity = kin.end_point_velocity_m_s(
        model.chain.__class__(model.chain.segments[:7]),
        np.array(model.initial_theta_rad)[:7],
        np.array(model.initial_omega_rad_s)[:7],
    )[0]
    assert np.max(np.abs(velocity)) < 1e-12


def test_phases_run_in_sequence_with_located_events(ds_run):
    model, sim = ds_run
    assert [e.name for e in sim.events][:2] == ["lead_foot_flat", "trail_toe_rise"]
    assert [e.phase for e in sim.events][:2] == ["ds1", "ds2"]
    assert set(sim.phase_index.tolist()) == {0, 1, 2}
    assert sim.events[0].time_s < sim.events[1].time_s < model.duration_s
    landed = sim.phase_index >= 1
    assert np.all(sim.theta_rad[landed, 0] == model.extras["lead_foot_flat_rad"])  # the lead foot is flat
    assert np.all(sim.omega_rad_s[landed, 0] == 0.0)
    assert np.all(sim.theta_rad[sim.phase_index < 2, 7] == -np.pi / 2)  # toe flat until toe rise
    assert np.ptp(sim.theta_rad[sim.phase_index == 2, 7]) > 0  # then it turns on its tip


def test_loop_stays_closed_and_contacts_add_up(ds_run):
    model, sim = ds_run
    assert np.max(loop_closure_error_m(model.chain, sim.theta_rad, sim.loop.end_m)) < 1e-9
    total = sim.grf_lead_N + sim.grf_trail_N
    assert np.max(np.abs(total - sim.grf_N)) < 1e-9
    joints = kin.joint_positions_m(model.chain, sim.theta_rad)
    toe_tip = joints[:, 8]
    assert np.max(np.abs(toe_tip - toe_tip[0])) < 1e-9  # the trailing toe tip never slides


def test_toe_rises_when_the_cop_reaches_the_toe_tip(ds_run):
    model, sim = ds_run
    ds2 = np.flatnonzero(sim.phase_index == 1)
    toe = model.extras["toe_length_m"]
    tip_moment = sim.joint_moments_Nm[ds2, 7] - toe * sim.grf_trail_N[ds2, 1]  # toe equilibrium
    assert np.max(np.abs(tip_moment - sim.end_moment_Nm[ds2])) < 1e-9  # = the hold's moment at the tip
    assert np.all(tip_moment < 0)  # COP behind the tip while flat
    time = sim.time_s[ds2]
    at_release = tip_moment[-1] + (tip_moment[-1] - tip_moment[-2]) / (time[-1] - time[-2]) * (
        sim.events[1].time_s - time[-1]
    )
    assert abs(at_release) < 0.02 * abs(tip_moment[0])  # … and reaching it at the located event


def test_lead_foot_landing_is_a_plastic_impact():
    """At foot flat the velocities jump to B-metric projection onto the new constraints: the impulse
    acts only through them, B Δθ̇ = Aᵀν (A: the held foot and toe, the closure), and energy is lost."""
    model = build("ds")
    sim = simulate_model(model, duration_s=0.06, stop_when_unloaded=False)
    k = np.searchsorted(sim.time_s, sim.events[0].time_s)
    assert sim.time_s[k] == sim.events[0].time_s and sim.phase_index[k] == 1  # the state after it
    kinetic = sim.energy_J - model.chain.gravity_m_s2 * np.einsum(
        "i,ki->k", model.chain.arrays().m_kg, kin.cm_positions_m(model.chain, sim.theta_rad)[:, :, 1]
    )
    assert kinetic[k] < kinetic[k - 1]  # energy is lost at foot flat
    before = simulate_model(model, duration_s=sim.time_s[k], stop_when_unloaded=False)
    theta, jump = before.theta_rad[-1], sim.omega_rad_s[k] - before.omega_rad_s[-1]
    length = model.chain.arrays().l_m
    A = np.stack([np.eye(model.n)[0], np.eye(model.n)[7], -length * np.cos(theta), -length * np.sin(theta)])
    impulse = mass_matrix(model.chain, theta) @ jump
    nu = np.linalg.lstsq(A.T, impulse, rcond=None)[0]
    assert np.max(np.abs(A.T @ nu - impulse)) < 1e-9 * np.max(np.abs(impulse))  # only constraint impulses
    assert np.max(np.abs(A @ sim.omega_rad_s[k])) < 1e-12


def test_unsupported_body_leaves_the_ground_at_foot_flat():
    """With no moments the body falls through double support (total vertical GRF a few % BW); once
    the lead foot stops, the contact would have to pull: the run reports it there."""
    model = build("ds")
    sim = simulate_model(model)
    assert sim.status is Status.LEFT_GROUND
    assert [e.name for e in sim.events] == ["lead_foot_flat", "left_ground"]
    assert sim.events[1].time_s == sim.events[0].time_s


def test_a_loop_pulled_apart_is_a_status_not_nans():
    """The trailing MET pushed forward by a large moment until the trailing tibia and foot cannot
    reach it any more (or stretch straight): a status and finite arrays up to there."""
    model = build("ds")
    nodes = np.zeros((2, model.n))
    nodes[:, 6] = -3000.0  # trailing ankle
    schedule = MomentSchedule.from_nodes([0.0, 0.09], nodes)
    sim = simulate_model(model, moments=schedule, stop_when_unloaded=False)
    assert sim.status is Status.LOOP_CANNOT_CLOSE
    assert "cannot close" in sim.message
    assert np.all(np.isfinite(sim.theta_rad)) and np.all(np.isfinite(sim.grf_N))
