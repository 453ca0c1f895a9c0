"""Bad input gets a clear GaitlabError; trouble during a run a Status, never NaNs; moment splines."""

from __future__ import annotations

import numpy as np
import pytest
from dyn_chains import FOUR_BAR_THETA0, four_bar, model2, model3
from scipy.interpolate import CubicSpline

from gaitlab.pipeline.dynamics.chain_model import Chain, Segment
from gaitlab.pipeline.dynamics.closed_chain import ClosedLoop
from gaitlab.pipeline.dynamics.foot_constraint import flat_foot
from gaitlab.pipeline.dynamics.moment_splines import MomentSchedule
from gaitlab.pipeline.dynamics.open_chain import forward_dynamics
from gaitlab.pipeline.dynamics.simulation import Status, simulate
from gaitlab.pipeline.errors import GaitlabError


def test_negative_mass_is_refused():
    with pytest.raises(GaitlabError, match="mass"):
        Segment("thigh", -8.0, 0.2, 0.0, 0.4, 0.1)


@pytest.mark.parametrize(
    "theta0, omega0, match",
    [
        ([0.1, 0.2], [0.0, 0.0, 0.0], "theta0_rad: expected 3"),
        ([0.1, np.nan, 0.0], [0.0, 0.0, 0.0], "finite"),
        ([0.1, 0.2, 0.0], [0.0, np.inf, 0.0], "finite"),
    ],
)
def test_wrong_lengths_and_nan_are_refused(theta0, omega0, match):
    with pytest.raises(GaitlabError, match=match):
        simulate(model3(), theta0, omega0, None, 0.1, 1e-3)


@pytest.mark.parametrize(
    "duration_s, dt_s", [(0.1, 0.0), (0.1, -1e-3), (0.0, 1e-3), (np.nan, 1e-3), (1e3, 1e-6)]
)
def test_bad_times_are_refused(duration_s, dt_s):
    with pytest.raises(GaitlabError):
        simulate(model3(), [0.1, 0.2, 0.0], [0.0, 0.0, 0.0], None, duration_s, dt_s)


def test_moment_schedule_for_another_chain_is_refused():
    with pytest.raises(GaitlabError, match="joints"):
        simulate(model3(), [0.1, 0.2, 0.0], [0.0] * 3, MomentSchedule.zeros(2), 0.1, 1e-3)
    with pytest.raises(GaitlabError):
        forward_dynamics(model3(), [0.1, 0.2], [0.0] * 3, [0.0] * 3)


def test_closed_chain_whose_ends_are_too_far_apart_is_refused():
    with pytest.raises(GaitlabError, match="cannot close"):
        simulate(
            four_bar(),
            FOUR_BAR_THETA0,
            [0.0] * 4,
            None,
            0.1,
            1e-3,
            constraint=ClosedLoop(end_m=(-3.0, 0.0), dependent=(2, 3)),
        )


def test_moving_held_segment_is_refused():
    chain = model3()
    with pytest.raises(GaitlabError, match="initial angular velocity must be 0"):
        simulate(
            chain,
            [0.9, 0.2, 0.0],
            [1.0, 0.0, 0.0],
            None,
            0.1,
            1e-3,
            holds=[flat_foot(chain, [0.9, 0.2, 0.0])],
        )


def test_leaving_the_ground_is_a_status_not_nans():
    # a fast swing over the top: the centripetal pull exceeds the weight and the pin would pull down
    sim = simulate(model2(), [0.3, 0.0], [-3.0, 0.0], None, 0.5, 1e-3)
    assert sim.status is Status.LEFT_GROUND and sim.events[-1].name == "left_ground"
    assert 0.1 < sim.time_s[-1] == sim.events[-1].time_s < 0.5
    assert sim.grf_N[-1, 1] == pytest.approx(0.0, abs=1e-6)
    assert np.all(np.isfinite(sim.theta_rad)) and np.all(sim.grf_N[:-1, 1] > 0)
    assert "ground" in sim.message


def test_loop_that_opens_during_the_run_is_a_status():
    sim = simulate(
        four_bar(),
        FOUR_BAR_THETA0,
        [-2.0, -1.0, 0.0, 0.0],
        None,
        1.0,
        1e-3,
        constraint="closed",
        stop_when_unloaded=False,
    )
    assert sim.status is Status.LOOP_CANNOT_CLOSE and "cannot close" in sim.message
    assert np.all(np.isfinite(sim.theta_rad)) and sim.time_s[-1] < 1.0


def test_singular_chain_is_a_status_not_nans():
    chain = Chain((Segment("leg", 10.0, 0.5, 0.0, 1.0, 1.0), Segment("ghost", 0.0, 0.0, 0.0, 0.5, 0.0)))
    sim = simulate(chain, [0.1, 0.2], [0.0, 0.0], None, 0.1, 1e-3)
    assert sim.status is Status.NUMERICAL_FAILURE and sim.time_s.shape[0] == 0
    assert "numerical failure" in sim.message


@pytest.mark.parametrize("m", [2, 3, 4, 7, 21])
def test_moment_spline_is_matlab_not_a_knot(m):
    rng = np.random.default_rng(m)
    times = np.sort(rng.uniform(0, 0.36, m)) if m > 3 else np.linspace(0, 0.36, m)
    nodes = rng.uniform(-50, 50, (m, 2))
    schedule = MomentSchedule.from_nodes(times, nodes)
    assert np.allclose(schedule(times), nodes, atol=1e-10)
    t = np.linspace(-0.05, 0.4, 200)
    values = schedule(t)
    if m == 2:  # MATLAB: the straight line
        expected = nodes[0] + (t[:, None] - times[0]) * (nodes[1] - nodes[0]) / (times[1] - times[0])
        assert np.allclose(values, expected, atol=1e-9)
    elif m == 3:  # MATLAB: the parabola through the three nodes
        for j in range(2):
            assert np.allclose(values[:, j], np.polyval(np.polyfit(times, nodes[:, j], 2), t), atol=1e-8)
    else:  # not-a-knot: 3rd derivative continuous at knots 2, m−1
        third = 6 * schedule.coefs[:, 3, :]
        assert np.allclose(third[0], third[1], atol=1e-6 * np.abs(third).max())
        assert np.allclose(third[-1], third[-2], atol=1e-6 * np.abs(third).max())
        reference = CubicSpline(times, nodes, bc_type="not-a-knot")
        assert np.allclose(values, reference(t), atol=1e-9)


def test_moment_spline_refuses_bad_nodes():
    with pytest.raises(GaitlabError):
        MomentSchedule.from_nodes([0.0, 0.1, 0.1], np.zeros((3, 2)))
    with pytest.raises(GaitlabError):
        MomentSchedule.from_nodes([0.0, 0.1], np.zeros((3, 2)))
    with pytest.raises(GaitlabError):
        MomentSchedule.from_nodes([0.0, 0.1], [[0.0, np.nan], [0.0, 0.0]])
