"""Thesis Chapter 3 reproduced: Models 1 and 2 at Table 3.2's speeds, compared with Table 3.3."""

import numpy as np
import pytest

from gaitlab.pipeline.thesis.chapter3 import SPEEDS, THESIS_TABLE_3_3, markdown, table_3_3


@pytest.fixture(scope="module")
def chapter3():
    return table_3_3()


def test_every_run_hits_its_step_length_and_cadence(chapter3):
    for speed, pair in chapter3["runs"].items():
        step_length, cadence = SPEEDS[speed]
        for run in pair:
            assert run.simulation.ok
            assert run.simulation.time_s[-1] == pytest.approx(60.0 / cadence, abs=1e-12)
            assert run.simulation.theta_rad[-1, 0] == pytest.approx(-run.theta0_rad, abs=1e-6)
            leg = 0.95
            assert 2 * leg * np.sin(run.theta0_rad) == pytest.approx(step_length)


def test_vertical_grf_stays_below_bodyweight(chapter3):
    """§3.7: the IP's vertical GRF is always below bodyweight (the CM always accelerates down)."""
    for pair in chapter3["runs"].values():
        for run in pair:
            assert np.all(run.grf_percent_bw[:, 1] < 100.0)
            assert np.all(run.grf_percent_bw[:, 1] > 0.0)


def test_grf_components_add_up_to_the_total(chapter3):
    for pair in chapter3["runs"].values():
        for run in pair:
            parts = sum(run.components_percent_bw.values())
            assert np.max(np.abs(parts - run.grf_percent_bw)) < 1e-9
        assert np.max(np.abs(pair[0].components_percent_bw["muscular"])) < 1e-12  # Model 1: no muscles


def test_model1_minus_model2_differences_match_table_3_3(chapter3):
    """Every entry of Table 3.3 within 10 % (or 0.01 for the rounded velocity rows)."""
    for key, thesis in THESIS_TABLE_3_3.items():
        for speed, values in thesis.items():
            ours = chapter3["rows"][key][speed]
            for axis in (0, 1):
                tolerance = max(0.10 * values[axis], 0.01)
                assert abs(ours[axis] - values[axis]) <= tolerance, (key, speed, axis, ours, values)


def test_markdown_table_has_every_row(chapter3):
    text = markdown(chapter3)
    assert text.count("\n| ") >= 8 + 6
