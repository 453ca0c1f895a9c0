"""The double-support model: closed chain kept closed, contact forces, phases ds1 → ds2 → ds3."""

import numpy as np
import pytest

from gaitlab.pipeline.dynamics import chain_kinematics as kin
from gaitlab.pipeline.dynamics.moment_splines import MomentSchedule
from gaitlab.pipeline.models.ladder import build
from gaitlab.pipeline.models.runner import run_ladder

TOE_RAMP_NM = (0.0, 0.0, 0.0, 0.0, 3.0, 6.0)  # trailing-metatarsal moment nodes over 0.09 s


@pytest.fixture(scope="module")
def ds_run():
    model = build("ds")
    nodes = np.zeros((6, model.n))
    nodes[:, 7] = TOE_RAMP_NM
    return model, run_ladder(model, moments=MomentSchedule.from_nodes(np.linspace(0, 0.09, 6), nodes))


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
    ds2 = sim.phase_index == 1
    assert np.all(sim.theta_rad[ds2, 0] == model.extras["lead_foot_flat_rad"])  # the lead foot is flat
    assert np.all(sim.omega_rad_s[ds2, 0] == 0.0)
    assert np.all(sim.theta_rad[sim.phase_index < 2, 7] == -np.pi / 2)  # toe flat until toe rise
    assert np.ptp(sim.theta_rad[sim.phase_index == 2, 7]) > 0  # then it turns on its tip


def test_loop_stays_closed_and_contacts_add_up(ds_run):
    model, sim = ds_run
    assert sim.closure_error_m < 1e-9
    total = sim.contact_grf_N["lead"] + sim.contact_grf_N["trail"]
    assert np.max(np.abs(total - sim.grf_N)) < 1e-9
    joints = kin.joint_positions_m(model.chain, sim.theta_rad)
    toe_tip = joints[:, 8]
    assert np.max(np.abs(toe_tip - toe_tip[0])) < 1e-9  # the trailing toe tip never slides


def test_toe_rises_when_the_cop_reaches_the_toe_tip(ds_run):
    model, sim = ds_run
    ds2 = np.flatnonzero(sim.phase_index == 1)
    toe = model.extras["toe_length_m"]
    tip_moment = sim.joint_moments_Nm[ds2, 7] - toe * sim.contact_grf_N["trail"][ds2, 1]
    assert np.all(tip_moment < 0)  # COP behind the tip while flat
    assert tip_moment[-1] > -0.05 * abs(tip_moment[0]) - 0.1  # … and next to it at the last sample


def test_lead_foot_landing_is_a_plastic_impact():
    model = build("ds")
    sim = run_ladder(model, duration_s=0.06)
    k = np.searchsorted(sim.time_s, sim.events[0].time_s)
    kinetic = sim.energy_J - model.chain.gravity_m_s2 * np.einsum(
        "i,ki->k", model.chain.arrays().m_kg, kin.cm_positions_m(model.chain, sim.theta_rad)[:, :, 1]
    )
    assert kinetic[k] < kinetic[k - 1]  # energy is lost at foot flat


def test_a_loop_that_cannot_close_is_a_status_not_nans(monkeypatch):
    from gaitlab.pipeline.models import phase_geometry

    model = build("ds")
    real = phase_geometry.PhaseGeometry.at_start

    def unreachable(model_, phase, theta):
        geometry = real(model_, phase, theta)
        return phase_geometry.PhaseGeometry(
            geometry.origin_m, geometry.target_m + np.array([3.0, 0.0]), geometry.far_joint
        )

    monkeypatch.setattr(phase_geometry.PhaseGeometry, "at_start", staticmethod(unreachable))
    sim = run_ladder(model, duration_s=0.02)
    assert sim.status == "loop_cannot_close"
    assert "cannot close" in sim.message
    assert np.all(np.isfinite(sim.theta_rad)) and np.all(np.isfinite(sim.grf_N))
