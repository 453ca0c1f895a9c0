"""Winter's normal gait as single-support segment-angle targets (thesis §4.5.3, Eqs 4.21–4.22).

Winter gives joint angles, the thesis's cost needs segment angles (absolute, from the vertical,
anticlockwise positive, walking towards +x; contracts.md). With the HAT vertical (thesis §4.5.3:
"a fair approximation was a mean value of zero … vertical HAT segment … ± 5°"):

    φ_femur = hip flexion                 (hip flexion is the thigh relative to the trunk)
    φ_tibia = φ_femur − knee flexion      (knee flexion = φ_femur − φ_tibia, docs/fits.md)
    φ_foot  = φ_tibia + dorsiflexion + c  (dorsiflexion = φ_foot − φ_tibia − c)

φ_foot is the angle of the MET→ankle line (`gaitlab.pipeline.models.single_support`), so c is a neutral
offset. Winter's ankle angle is 0 in the neutral standing posture, but its mean φ_tibia + dorsiflexion
is not constant while the foot is down (−6.5° … −3.8° over 10–40 % of the cycle), so c is chosen
to put Winter's foot at the model's flat angle on average over mid stance (10–40 %, before Winter's
heel off): c = θ_flat − mean(φ_tibia + dorsiflexion) (= θ_flat + 5.0°). A neutral offset of exactly
θ_flat would hold the foot 4–6.5° below flat all through mid stance.

Windows: the thesis runs double support over 0–10 % of the cycle (0.09 s, §5.4, §5.4.1: "the final
time instant being the same as the initial time instant in the single support simulations") and
single support over the 40 % after it (0.36 s, §4.5), so the stance leg is 10→50 % and the swing
leg 60→100 % of Winter's cycle, stretched onto the model's 0.36 s (Winter's own cycle, 1.1396 s,
would give 0.456 s; his vertical GRF falls to 3.4 %BW only at 62 %, so his opposite toe off is
nearer 12 %, which `gaitlab.pipeline.models.single_support` uses for its initial states).

SD (for Eq. 4.21): Winter_normal_BioMAC (`gaitlab.pipeline.normative.sets.read_winter_biomac`) gives the SD of the
joint angles only. Assuming independent joint-angle deviations, the segment-angle SDs are the
root-sum-squares along the chain from the (vertical) HAT: SD_femur = SD_hip, SD_tibia =
√(SD_hip² + SD_knee²), SD_foot = √(SD_hip² + SD_knee² + SD_ankle²); the HAT's is the thesis's 5°.
Winter's own segment-angle SDs (1991 book) are not public as data (../shared/data/normative/SOURCES.md).

GRF (%BW, Winter_normal_BioMAC means) and moments (N·m/kg, Winter_normal.csv, extensor /
plantarflexor positive) are returned for the Table 4.5–4.8 comparisons; they are not fitted.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline

from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.models.reference_moments import WINTER_CSV
from gaitlab.pipeline.normative.sets import read_winter_biomac

STANCE_PERCENT = (10.0, 50.0)
SWING_PERCENT = (60.0, 100.0)
MID_STANCE_PERCENT = (10.0, 40.0)
HAT_SD_DEG = 5.0
SEGMENTS = ("lead_foot", "lead_tibia", "lead_femur", "hat", "trail_femur", "trail_tibia", "trail_foot")


@dataclass(frozen=True)
class NormalTargets:
    """Winter's single support on the model's time base `time_s` (k,).

    angles_deg / sd_deg: segment -> (k,) contract segment angles (SEGMENTS names);
    grf_percent_bw: 'x'|'y' -> (k,) stance-foot GRF mean; moments_Nm_kg: 'lead_hip'… -> (k,)
    Winter's extensor/plantarflexor-positive moments; foot_offset_deg: c above."""

    time_s: np.ndarray
    angles_deg: dict
    sd_deg: dict
    grf_percent_bw: dict
    moments_Nm_kg: dict
    foot_flat_deg: float
    foot_offset_deg: float


def _spline(percent_grid: np.ndarray, values: np.ndarray, percent: np.ndarray) -> np.ndarray:
    """Winter's 2 % samples interpolated by a cubic spline (thesis §4.5.3: MATLAB's spline), periodic
    over the cycle when the 100 % sample repeats the 0 % one."""
    grid, vals = np.asarray(percent_grid, float), np.asarray(values, float)
    periodic = np.isclose(grid[-1] - grid[0], 100.0) and np.isclose(vals[-1], vals[0])
    spline = CubicSpline(grid, vals, bc_type="periodic" if periodic else "not-a-knot")
    return spline(np.mod(percent, 100.0) if periodic else np.clip(percent, grid[0], grid[-1]))


def _percent(time_s: np.ndarray, window: tuple[float, float], duration_s: float) -> np.ndarray:
    lo, hi = window
    return lo + (hi - lo) * np.asarray(time_s, float) / duration_s


def _winter_moments(percent: np.ndarray) -> dict:
    """Winter_normal.csv moments (N·m/kg; hip, knee extensor +, ankle plantarflexor +) at percent."""
    with WINTER_CSV.open(encoding="utf-8-sig") as handle:
        rows = [r for r in csv.reader(handle) if len(r) > 11 and r[0].strip().isdigit()]
    table = np.array([[float(r[c]) for c in (1, 9, 10, 11)] for r in rows])
    at = lambda col: _spline(table[:, 0], table[:, col], percent)  # noqa: E731
    return {"hip": at(1), "knee": at(2), "ankle": at(3)}


def _joint_angles(percent: np.ndarray) -> tuple[dict, dict]:
    normal = read_winter_biomac()
    mean, sd = {}, {}
    for name, channel in (
        ("hip", "hip_flexion_deg"),
        ("knee", "knee_flexion_deg"),
        ("ankle", "ankle_dorsiflexion_deg"),
    ):
        band = normal.band(channel)
        if band.sd is None:
            raise GaitlabError(
                f"Winter's normal set has no SD for {channel}: the tracking cost (Eq. 4.21) needs it"
            )
        mean[name], sd[name] = (
            _spline(band.percent, band.mean, percent),
            _spline(band.percent, band.sd, percent),
        )
    return mean, sd


def _leg(percent: np.ndarray, offset_deg: float) -> tuple[dict, dict]:
    """Segment angles and SDs of one leg at `percent` of the cycle (HAT vertical)."""
    mean, sd = _joint_angles(percent)
    femur = mean["hip"]
    tibia = femur - mean["knee"]
    foot = tibia + mean["ankle"] + offset_deg
    sd_femur = sd["hip"]
    sd_tibia = np.hypot(sd["hip"], sd["knee"])
    sd_foot = np.hypot(sd_tibia, sd["ankle"])
    return {"foot": foot, "tibia": tibia, "femur": femur}, {
        "foot": sd_foot,
        "tibia": sd_tibia,
        "femur": sd_femur,
    }


def foot_offset_deg(foot_flat_deg: float) -> float:
    """c = θ_flat − mean over mid stance of (φ_tibia + dorsiflexion) (module docstring)."""
    percent = np.linspace(*MID_STANCE_PERCENT, 29)
    raw, _ = _leg(percent, 0.0)
    return float(foot_flat_deg - np.mean(raw["foot"]))


def normal_targets(
    time_s: np.ndarray,
    duration_s: float,
    foot_flat_deg: float,
    stance_percent: tuple[float, float] = STANCE_PERCENT,
    swing_percent: tuple[float, float] = SWING_PERCENT,
) -> NormalTargets:
    """Winter's single support at model instants `time_s` (k,) of a `duration_s` phase (other
    windows of the cycle for the lead/stance and trail/swing leg: double support, normative_ds)."""
    time_s = np.asarray(time_s, float)
    if duration_s <= 0 or time_s.min() < -1e-9 or time_s.max() > duration_s + 1e-9:
        raise GaitlabError(f"normal targets need instants within 0…{duration_s} s")
    offset = foot_offset_deg(foot_flat_deg)
    p_stance = _percent(time_s, stance_percent, duration_s)
    p_swing = _percent(time_s, swing_percent, duration_s)
    stance, stance_sd = _leg(p_stance, offset)
    swing, swing_sd = _leg(p_swing, offset)
    angles = {f"lead_{k}": v for k, v in stance.items()} | {f"trail_{k}": v for k, v in swing.items()}
    sds = {f"lead_{k}": v for k, v in stance_sd.items()} | {f"trail_{k}": v for k, v in swing_sd.items()}
    angles["hat"], sds["hat"] = np.zeros_like(time_s), np.full_like(time_s, HAT_SD_DEG)
    normal = read_winter_biomac()
    grf = {}
    for axis in ("x", "y"):
        band = normal.band(f"grf_{axis}_percent_bw")
        grf[axis] = _spline(band.percent, band.mean, p_stance)
    lead, trail = _winter_moments(p_stance), _winter_moments(p_swing)
    moments = {f"lead_{k}": v for k, v in lead.items()} | {f"trail_{k}": v for k, v in trail.items()}
    return NormalTargets(time_s, angles, sds, grf, moments, float(foot_flat_deg), offset)


def heel_rise_time_s(targets: NormalTargets, drop_deg: float = 3.0) -> float | None:
    """First instant Winter's stance foot is `drop_deg` below flat (docs/fits.md's heel-rise rule);
    None if it never is."""
    below = np.flatnonzero(targets.angles_deg["lead_foot"] < targets.foot_flat_deg - drop_deg)
    return None if len(below) == 0 else float(targets.time_s[below[0]])
