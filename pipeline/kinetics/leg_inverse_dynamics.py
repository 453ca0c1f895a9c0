"""Experimental planar inverse dynamics of one leg: foot–shank–thigh, bottom-up from the measured GRF.

The same Newton–Euler balance as the engine (`gaitlab.pipeline.dynamics.inverse_dynamics`, thesis §3.5 and
Eq. 3.13), but on MEASURED joint centres instead of a rigid chain's: marker-derived segment lengths
change a little from frame to frame, so the engine's θ-only kinematics cannot place the joints where
the markers are. Segment i (0 foot MET→ankle, 1 tibia ankle→knee, 2 femur knee→hip) has its distal
joint p_i, proximal joint p_{i+1} and its CM at c_i = p_i + (d_i/l_i)(p_{i+1} − p_i) (Winter's
CM fraction, e = 0). With F_i the force ON segment i at p_i (F_0 = GRF at the COP) and M_i the
moment of the contract's sign (M_i turns segment i−1 anticlockwise and segment i clockwise):

    F_{i+1} = F_i − m_i (a_i + g ŷ)
    M_{i+1} = M_i − (p_i − c_i) × F_i + (p_{i+1} − c_i) × F_{i+1} + I_i θ̈_i,   M_0 = −(cop − p_0) × GRF

Returned: M_1 (ankle), M_2 (knee), M_3 (hip), N·m. In this sign a plantarflexor ankle moment is
negative, a knee extensor moment positive and a hip extensor moment negative (docs/processing.md).
Accelerations come from a low-pass copy of the positions (`lowpass`: zero-lag Butterworth).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import butter, filtfilt

from gaitlab.pipeline.dynamics.chain_model import Segment
from gaitlab.pipeline.errors import GaitlabError

G_M_S2 = 9.81
POINTS = ("met", "ankle", "knee", "hip")  # distal → proximal
SEGMENTS = ("foot", "tibia", "femur")
JOINTS = ("ankle", "knee", "hip")


@dataclass(frozen=True)
class LegKinematics:
    """Per-sample kinematics of one leg, SI units.

    points_m (k, 4, 2) MET, ankle, knee, hip; cm_acc_m_s2 (k, 3, 2); alpha_rad_s2 (k, 3)."""

    points_m: np.ndarray
    cm_acc_m_s2: np.ndarray
    alpha_rad_s2: np.ndarray


def lowpass(values: np.ndarray, rate_hz: float, cutoff_hz: float | None, order: int = 4) -> np.ndarray:
    """Zero-lag Butterworth low-pass (filtfilt; `order` is the design order, the pass doubles it)
    along axis 0 of `values` (k, ...), each finite run filtered on its own (gaps stay NaN; a run
    too short to filter stays raw). `cutoff_hz` None → a copy."""
    out = np.array(values, dtype=float)
    if cutoff_hz is None:
        return out
    if not 0 < cutoff_hz < rate_hz / 2:
        raise GaitlabError(
            f"low-pass cut-off {cutoff_hz} Hz must lie between 0 and half the marker rate ({rate_hz / 2} Hz)"
        )
    b, a = butter(order, cutoff_hz / (rate_hz / 2))
    flat = out.reshape(out.shape[0], -1)
    for column in range(flat.shape[1]):
        finite = np.isfinite(flat[:, column])
        edges = np.flatnonzero(np.diff(np.concatenate([[0], finite.astype(int), [0]])))
        for start, stop in zip(edges[::2], edges[1::2], strict=True):
            if stop - start > 3 * max(len(a), len(b)):
                flat[start:stop, column] = filtfilt(b, a, flat[start:stop, column])
    return flat.reshape(out.shape)


def segment_angles_rad(points_m: np.ndarray) -> np.ndarray:
    """(k, 3) contract segment angles (distal→proximal axis from vertical, anticlockwise)."""
    axis = points_m[:, 1:] - points_m[:, :-1]
    return np.arctan2(-axis[..., 0], axis[..., 1])


def cm_positions_m(points_m: np.ndarray, segments: tuple[Segment, ...]) -> np.ndarray:
    """(k, 3, 2) CMs at Winter's fraction d/l along each measured distal→proximal line."""
    fraction = np.array([s.d_m / s.l_m for s in segments])[None, :, None]
    return points_m[:, :-1] + fraction * (points_m[:, 1:] - points_m[:, :-1])


def unwrap_gaps(angles_rad: np.ndarray) -> np.ndarray:
    """`np.unwrap` along axis 0 of each column over its finite samples only: NaN gaps stay NaN and
    do not spread (np.unwrap's running sum turns every sample after the first NaN into NaN, which
    nulled a whole window's moments when a marker had a gap anywhere before it)."""
    out = np.array(angles_rad, dtype=float)
    flat = out.reshape(out.shape[0], -1)
    for column in range(flat.shape[1]):
        finite = np.isfinite(flat[:, column])
        flat[finite, column] = np.unwrap(flat[finite, column])
    return flat.reshape(out.shape)


def leg_kinematics(points_m: np.ndarray, rate_hz: float, segments: tuple[Segment, ...]) -> LegKinematics:
    """Accelerations by central differences (np.gradient, 2nd order) of the given (already
    low-passed) points (k, 4, 2) sampled at `rate_hz`."""
    points_m = np.asarray(points_m, dtype=float)
    if points_m.ndim != 3 or points_m.shape[1:] != (4, 2) or points_m.shape[0] < 3:
        raise GaitlabError(f"leg points: expected (k >= 3, 4, 2) MET/ankle/knee/hip, got {points_m.shape}")
    dt = 1.0 / rate_hz
    theta = unwrap_gaps(segment_angles_rad(points_m))
    cms = cm_positions_m(points_m, segments)
    alpha = np.gradient(np.gradient(theta, dt, axis=0), dt, axis=0)
    acc = np.gradient(np.gradient(cms, dt, axis=0), dt, axis=0)
    return LegKinematics(points_m, acc, alpha)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def leg_moments_Nm(
    kin: LegKinematics,
    segments: tuple[Segment, ...],
    grf_N: np.ndarray,
    cop_m: np.ndarray,
    gravity_m_s2: float = G_M_S2,
) -> np.ndarray:
    """(k, 3) ankle, knee, hip moments (module docstring) from `kin`, the GRF (k, 2) on the foot
    and its COP (k, 2), both in the sagittal frame. Zero GRF (swing): any finite COP. NaN in → NaN out."""
    if len(segments) != 3:
        raise GaitlabError(f"a leg has 3 segments (foot, tibia, femur), got {len(segments)}")
    k = kin.points_m.shape[0]
    grf_N, cop_m = np.asarray(grf_N, float), np.asarray(cop_m, float)
    if grf_N.shape != (k, 2) or cop_m.shape != (k, 2):
        raise GaitlabError(f"GRF and COP: expected ({k}, 2) each, got {grf_N.shape} and {cop_m.shape}")
    p, cms = kin.points_m, cm_positions_m(kin.points_m, segments)
    force = grf_N.copy()
    moment = -_cross(cop_m - p[:, 0], force)
    out = np.empty((k, 3))
    for i, seg in enumerate(segments):
        net = seg.m_kg * kin.cm_acc_m_s2[:, i].copy()
        net[:, 1] += seg.m_kg * gravity_m_s2
        above = force - net
        moment = (
            moment
            - _cross(p[:, i] - cms[:, i], force)
            + _cross(p[:, i + 1] - cms[:, i], above)
            + seg.I_kgm2 * kin.alpha_rad_s2[:, i]
        )
        out[:, i], force = moment, above
    return out


def measured_lengths_m(points_m: np.ndarray) -> dict[str, float]:
    """Median measured foot (MET–ankle), tibia and femur lengths (m) of points (k, 4, 2)."""
    lengths = np.linalg.norm(points_m[:, 1:] - points_m[:, :-1], axis=2)
    with np.errstate(all="ignore"):
        values = (
            np.nanmedian(np.where(np.isfinite(lengths), lengths, np.nan), axis=0)
            if np.isfinite(lengths).any()
            else np.full(3, np.nan)
        )
    return {name: float(v) for name, v in zip(SEGMENTS, values, strict=True)}
