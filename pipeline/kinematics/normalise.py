"""Time-normalisation of a half cycle and a subject's mean ± SD over trials (thesis §6.3.7–6.3.8).

    normalise_half_cycle(time_s, values, start_s, end_s, n_points=51, method="cubic") -> (51, ...)
    subject_statistics(curves) -> NormalisedStatistics           mean and SD per percentage point
    statistics_on_trial_time(stats, time_s, start_s, end_s) -> (mean, sd) on a trial's own frames

Thesis §6.3.7: "the data from each trial were normalised and interpolated to cover from 0 % to 50 %
of a gait cycle, in 1 % steps … from each percentage value, the mean magnitude over the five trials
was taken … This allowed the calculation of a standard deviation value for each percentage".
§6.3.8: one trial is the experimental data; "the standard deviation range values were those
evaluated from all five of that subject's trials … in terms of percentage gait cycle … adapted to
apply to the time length of the chosen trial": `statistics_on_trial_time` maps percent p to
t = start + (p/50)·(end − start) of the chosen trial and interpolates mean and SD at its frames.

Interpolation: not-a-knot cubic spline (as MATLAB's `spline`, which the thesis used for its moment
nodes; error O(h⁴) against O(h²) for linear on smooth kinematics). The 51 points are about as dense
as the 100 Hz frames of a 0.5 s half cycle, so a cubic keeps peaks that linear interpolation would
clip. `method="linear"` is available (it never overshoots; use it for signals with corners, e.g.
a GRF that starts at contact). Gaps: a target time between two samples of which one is NaN is NaN;
the spline runs through each gap-free stretch separately. SD is the sample SD (n − 1), as MATLAB's
`std`, which the thesis used.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline

from gaitlab.pipeline.errors import GaitlabError

HALF_CYCLE_PERCENT = 50.0


@dataclass(frozen=True)
class NormalisedStatistics:
    percent: np.ndarray  # (n_points,) 0 … 50
    mean: np.ndarray  # (n_points, ...) mean over trials
    sd: np.ndarray  # (n_points, ...) sample SD over trials (NaN with one trial)
    n_trials: int


def percent_points(n_points: int = 51) -> np.ndarray:
    """(n_points,) 0 … 50 % of the gait cycle (1 % steps for the default 51)."""
    return np.linspace(0.0, HALF_CYCLE_PERCENT, n_points)


def _interpolate_columns(
    time_s: np.ndarray, columns: np.ndarray, targets: np.ndarray, method: str
) -> np.ndarray:
    """(len(targets), k) columns (n, k) that share one pattern of valid samples, interpolated over
    each run of consecutive valid samples (one spline through all k columns per run)."""
    out = np.full((targets.size, columns.shape[1]), np.nan)
    valid = np.isfinite(columns[:, 0])
    # runs of consecutive valid samples: [start, stop)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], valid.astype(int), [0]])))
    for start, stop in zip(edges[::2], edges[1::2], strict=True):
        t, y = time_s[start:stop], columns[start:stop]
        slack = 1e-9 * max(1.0, abs(t[-1]))  # a target on a sample, up to rounding, is on it
        inside = (targets >= t[0] - slack) & (targets <= t[-1] + slack)
        if not inside.any():
            continue
        at = np.clip(targets[inside], t[0], t[-1])
        if method == "cubic" and t.size >= 4:
            out[inside] = CubicSpline(t, y, bc_type="not-a-knot", axis=0)(at)
        else:
            out[inside] = np.column_stack([np.interp(at, t, y[:, k]) for k in range(y.shape[1])])
    return out


def resample(
    time_s: np.ndarray, values: np.ndarray, targets_s: np.ndarray, method: str = "cubic"
) -> np.ndarray:
    """(len(targets), ...) values interpolated at `targets_s` (module docstring for gaps/method)."""
    if method not in ("cubic", "linear"):
        raise GaitlabError(f"interpolation method must be 'cubic' or 'linear', got {method!r}")
    time_s = np.asarray(time_s, float)
    values = np.asarray(values, float)
    if time_s.ndim != 1 or values.shape[:1] != time_s.shape:
        raise GaitlabError(
            f"time ({time_s.shape}) and values ({values.shape}) must share the first dimension"
        )
    if time_s.size < 2 or np.any(np.diff(time_s) <= 0):
        raise GaitlabError("times must be at least two strictly increasing samples")
    flat = values.reshape(time_s.size, -1)
    out = np.full((targets_s.size, flat.shape[1]), np.nan)
    # columns with the same gaps share their splines (markers' x, y, z; the common case: none)
    patterns: dict[bytes, list[int]] = {}
    for k, mask in enumerate(np.isfinite(flat).T):
        patterns.setdefault(np.packbits(mask).tobytes(), []).append(k)
    for group in patterns.values():
        out[:, group] = _interpolate_columns(time_s, flat[:, group], targets_s, method)
    return out.reshape((targets_s.size,) + values.shape[1:])


def normalise_half_cycle(
    time_s: np.ndarray,
    values: np.ndarray,
    start_s: float,
    end_s: float,
    n_points: int = 51,
    method: str = "cubic",
) -> np.ndarray:
    """(n_points, ...) `values` (n, ...) resampled at 0 … 50 % of the gait cycle over [start_s, end_s].

    The half cycle (lead contact → trailing foot's next contact) is 50 % of the cycle; point k is at
    t = start_s + k/(n_points − 1)·(end_s − start_s).
    """
    time_s = np.asarray(time_s, float)
    if time_s.ndim != 1 or time_s.size < 2:
        raise GaitlabError(f"normalising needs at least two samples in time, got shape {time_s.shape}")
    if not (np.isfinite(start_s) and np.isfinite(end_s)) or end_s <= start_s:
        raise GaitlabError(f"the half cycle must end after it starts (start {start_s} s, end {end_s} s)")
    if start_s < time_s[0] - 1e-9 or end_s > time_s[-1] + 1e-9:
        raise GaitlabError(
            f"the half cycle {start_s:.3f}–{end_s:.3f} s lies outside the data "
            f"({time_s[0]:.3f}–{time_s[-1]:.3f} s)"
        )
    if n_points < 2:
        raise GaitlabError("n_points must be at least 2")
    targets = start_s + (percent_points(n_points) / HALF_CYCLE_PERCENT) * (end_s - start_s)
    targets = np.clip(targets, time_s[0], time_s[-1])
    return resample(time_s, values, targets, method)


def subject_statistics(curves: list[np.ndarray] | np.ndarray) -> NormalisedStatistics:
    """Mean and sample SD per percentage point over a subject's normalised trials (thesis §6.3.7)."""
    stack = np.asarray([np.asarray(c, float) for c in curves])
    if stack.ndim < 2 or stack.shape[0] == 0:
        raise GaitlabError("subject statistics need at least one normalised trial")
    n_trials, n_points = stack.shape[0], stack.shape[1]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN points give NaN, quietly
        mean = np.nanmean(stack, axis=0)
        sd = np.nanstd(stack, axis=0, ddof=1) if n_trials > 1 else np.full(mean.shape, np.nan)
    return NormalisedStatistics(percent=percent_points(n_points), mean=mean, sd=sd, n_trials=n_trials)


def statistics_on_trial_time(
    stats: NormalisedStatistics, time_s: np.ndarray, start_s: float, end_s: float, method: str = "cubic"
) -> tuple[np.ndarray, np.ndarray]:
    """(mean, sd), each (len(time_s), ...), on a chosen trial's own times (thesis §6.3.8).

    Percent p ↔ t = start_s + (p/50)·(end_s − start_s); times outside [start_s, end_s] are NaN.
    """
    if end_s <= start_s:
        raise GaitlabError(f"the half cycle must end after it starts (start {start_s} s, end {end_s} s)")
    percent_at = (np.asarray(time_s, float) - start_s) / (end_s - start_s) * HALF_CYCLE_PERCENT
    return (
        resample(stats.percent, stats.mean, percent_at, method),
        resample(stats.percent, stats.sd, percent_at, method),
    )
