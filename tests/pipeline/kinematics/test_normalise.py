"""Half-cycle normalisation and subject statistics (gaitlab.pipeline.kinematics.normalise, thesis §6.3.7–6.3.8)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.kinematics.normalise import (
    normalise_half_cycle,
    percent_points,
    statistics_on_trial_time,
    subject_statistics,
)

RATE = 100.0


def _time(n=120, t0=0.3):
    return t0 + np.arange(n) / RATE


@settings(max_examples=40, deadline=None)
@given(
    a=st.floats(-1e3, 1e3),
    b=st.floats(-1e3, 1e3),
    start=st.floats(0.3, 0.6),
    span=st.floats(0.2, 0.5),
    method=st.sampled_from(["cubic", "linear"]),
)
def test_linear_signals_are_reproduced_exactly(a, b, start, span, method):
    time = _time()
    out = normalise_half_cycle(time, a + b * time, start, start + span, method=method)
    targets = start + percent_points() / 50.0 * span
    np.testing.assert_allclose(out, a + b * targets, atol=1e-9 * (1 + abs(a) + abs(b)))


@settings(max_examples=30, deadline=None)
@given(shift=st.floats(-5, 5), start_frame=st.integers(0, 40), length=st.integers(20, 70))
def test_shift_invariance_and_endpoints_on_samples(shift, start_frame, length):
    time = _time()
    values = np.sin(7 * time)[:, None] * [1.0, -2.0]  # (n, 2)
    start, end = time[start_frame], time[start_frame + length]
    out = normalise_half_cycle(time, values, start, end)
    moved = normalise_half_cycle(time + shift, values, start + shift, end + shift)
    np.testing.assert_allclose(out, moved, atol=1e-9)
    np.testing.assert_allclose(out[0], values[start_frame], atol=1e-12)
    np.testing.assert_allclose(out[-1], values[start_frame + length], atol=1e-12)
    assert out.shape == (51, 2)


def test_cubic_beats_linear_on_smooth_kinematics():
    time = _time()

    def truth(t):  # a joint angle, 1.1 s cycle
        return 20 * np.sin(2 * np.pi * t / 1.1)

    start, end = 0.35, 0.9
    exact = truth(start + percent_points() / 50 * (end - start))
    cubic = normalise_half_cycle(time, truth(time), start, end)
    linear = normalise_half_cycle(time, truth(time), start, end, method="linear")
    assert np.abs(cubic - exact).max() < 1e-4 < np.abs(linear - exact).max()


def test_gaps_stay_gaps():
    time = _time()
    values = np.cos(time)
    values[50:53] = np.nan
    out = normalise_half_cycle(time, values, time[30], time[80])
    in_gap = np.isin(np.arange(51) + 30, [50, 51, 52])
    # point k sits on frame 30 + k: frames 50–52 are the gap; 49 and 53 are seen, so they stay
    assert np.isnan(out[in_gap]).all() and np.isfinite(out[~in_gap]).all()


def test_bad_windows_are_errors():
    time = _time()
    with pytest.raises(GaitlabError, match="end after it starts"):
        normalise_half_cycle(time, time, 0.8, 0.5)
    with pytest.raises(GaitlabError, match="outside the data"):
        normalise_half_cycle(time, time, 0.1, 0.5)
    with pytest.raises(GaitlabError, match="share the first dimension"):
        normalise_half_cycle(time, time[:-1], 0.4, 0.5)
    with pytest.raises(GaitlabError, match="at least two samples"):
        normalise_half_cycle(np.array([]), np.array([]), 0.4, 0.5)
    with pytest.raises(GaitlabError, match="'cubic' or 'linear'"):
        normalise_half_cycle(time, time, 0.4, 0.5, method="akima")


def test_subject_statistics_are_mean_and_sample_sd():
    rng = np.random.default_rng(3)
    curves = [rng.normal(size=(51, 2)) for _ in range(5)]
    stats = subject_statistics(curves)
    np.testing.assert_allclose(stats.mean, np.mean(curves, axis=0))
    np.testing.assert_allclose(stats.sd, np.std(curves, axis=0, ddof=1))
    assert stats.n_trials == 5 and stats.percent[-1] == 50.0
    assert np.isnan(subject_statistics(curves[:1]).sd).all()


def test_statistics_mapped_onto_a_chosen_trials_time():
    """§6.3.8: SD per % cycle adapted to the chosen trial's own duration."""
    percent = percent_points()
    curves = [np.sin(percent / 50 * np.pi) * k for k in (1.0, 2.0, 3.0)]
    stats = subject_statistics(curves)
    start, end = 0.40, 0.95  # the chosen trial
    grid_times = start + percent / 50 * (end - start)
    mean, sd = statistics_on_trial_time(stats, grid_times, start, end)
    np.testing.assert_allclose(mean, stats.mean, atol=1e-12)
    np.testing.assert_allclose(sd, stats.sd, atol=1e-12)
    mean, sd = statistics_on_trial_time(stats, np.array([0.2, (start + end) / 2, 1.2]), start, end)
    assert np.isnan(mean[[0, 2]]).all()
    assert mean[1] == pytest.approx(2.0) and sd[1] == pytest.approx(1.0)
