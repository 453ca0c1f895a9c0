"""Runs that start mid-way (on the same time grid), phases in sequence, plastic impacts."""

import numpy as np
import pytest
from dyn_chains import model3

from gaitlab.pipeline.dynamics.closed_chain import impact_velocities
from gaitlab.pipeline.dynamics.energy import kinetic_energy_J
from gaitlab.pipeline.dynamics.foot_constraint import Hold
from gaitlab.pipeline.dynamics.moment_splines import MomentSchedule
from gaitlab.pipeline.dynamics.open_chain import mass_matrix
from gaitlab.pipeline.dynamics.phases import Phase, simulate_phases
from gaitlab.pipeline.dynamics.simulation import AngleEvent, Status, simulate
from gaitlab.pipeline.errors import GaitlabError

THETA0 = np.array([0.2, 0.1, 0.0])
OMEGA0 = np.array([-1.0, -0.5, 0.3])
MOMENTS = MomentSchedule.from_nodes(
    [0.0, 0.1, 0.2, 0.3], np.array([[0, 5, -3]] * 4) * np.array([[1], [1], [2], [1]])
)


def test_a_run_split_in_two_is_the_same_run():
    chain = model3()
    whole = simulate(chain, THETA0, OMEGA0, MOMENTS, 0.3, 1e-3, stop_when_unloaded=False)
    first = simulate(chain, THETA0, OMEGA0, MOMENTS, 0.1234, 1e-3, stop_when_unloaded=False)
    assert first.time_s[-1] == pytest.approx(0.1234, abs=1e-15)  # the end, off the grid
    state = (first.theta_rad[-1], first.omega_rad_s[-1])
    second = simulate(chain, *state, MOMENTS, 0.3 - 0.1234, 1e-3, start_s=0.1234, stop_when_unloaded=False)
    assert second.time_s[0] == 0.1234 and second.time_s[1] == pytest.approx(0.124)  # back on the grid
    assert second.time_s[-1] == pytest.approx(0.3, abs=1e-15)
    on_grid = np.isin(np.round(whole.time_s, 9), np.round(second.time_s, 9))
    assert np.max(np.abs(whole.theta_rad[on_grid] - second.theta_rad[1:])) < 1e-10  # RK4 at 4th order


def test_the_start_must_be_a_time():
    with pytest.raises(GaitlabError, match="start_s"):
        simulate(model3(), THETA0, OMEGA0, None, 0.1, 1e-3, start_s=-1.0)


def test_plastic_impact_keeps_only_constraint_impulses_and_loses_energy():
    chain = model3()
    after = impact_velocities(chain, THETA0, OMEGA0, (1,), closed=False)
    assert after[1] == pytest.approx(0.0, abs=1e-14)
    impulse = mass_matrix(chain, THETA0) @ (after - OMEGA0)
    assert np.max(np.abs(np.delete(impulse, 1))) < 1e-12  # only on the stopped segment's coordinate
    assert kinetic_energy_J(chain, THETA0, after) < kinetic_energy_J(chain, THETA0, OMEGA0)
    assert np.array_equal(impact_velocities(chain, THETA0, OMEGA0, (), closed=False), OMEGA0)


def test_phases_switch_at_an_angle_with_an_impact_then_run_on_the_grid():
    """Model 3 free until its thigh reaches 0.05 rad, then the thigh held by the knee moment."""
    chain = model3()
    knee_held = Hold(1, 1, release_at_pivot=False, contact_side=0.0, name="knee_locked")
    phases = (
        Phase("free", end=AngleEvent("thigh_down", 1, 0.05, direction=-1)),
        Phase("locked", holds=(knee_held,)),
    )
    sim = simulate_phases(chain, phases, THETA0, OMEGA0, MOMENTS, 0.2, 1e-3, stop_when_unloaded=False)
    assert sim.status is Status.COMPLETED and sim.time_s[-1] == pytest.approx(0.2)
    (event,) = sim.events
    assert event.name == "thigh_down" and event.phase == "free"
    k = int(np.argmax(sim.phase_index == 1))
    assert sim.time_s[k] == event.time_s and sim.theta_rad[k, 1] == 0.05  # the state after the impact
    assert np.all(sim.omega_rad_s[k:, 1] == 0.0) and np.ptp(sim.theta_rad[k:, 1]) < 1e-12
    assert np.allclose(np.diff(sim.time_s[k + 1 :]), 1e-3)  # back on the grid
    assert sim.phase_names == ("free", "locked")


def test_a_hold_released_as_a_phase_end_must_lead_to_the_same_phase_without_it():
    foot = Hold(0, 0, name="heel_rise")
    with pytest.raises(GaitlabError, match="without that hold"):
        simulate_phases(
            model3(), (Phase("flat", (foot,), end="heel_rise"),), THETA0, 0 * OMEGA0, None, 0.1, 1e-3
        )
