"""Joint moments (N·m/kg) and powers (W/kg) of one leg over its gait cycles, clinical signs.

The planar Newton–Euler recursion of the trial document's moments (`gaitlab.pipeline.kinetics.
window_moments.window_moments_Nm`, docs/processing.md "Joint moments"), run per SIDE on that leg's
own hip centre (not the mean hip of the thesis's bilateral model), over the whole trial, and
evaluated at each cycle's 101 times with the foot's GRF and COP from the plates' analog samples.
Only cycles whose stance is one clean plate contact of that foot get kinetics
(`GaitCycle.kinetics`); a swing foot has zero GRF.

Signs: the engine's moments (thesis Eq. 3.13: plantarflexor ankle −, knee extensor +, hip
extensor −) become the clinical reports' INTERNAL moments with extensor / plantarflexor positive:
ankle = −M_ankle, knee = +M_knee, hip = −M_hip, divided by the body mass.
Power: the moment M_j turns the distal segment anticlockwise and the proximal one clockwise, so
the power it delivers is P_j = M_j (ω_distal − ω_proximal) (generation +, absorption −) with ω the
segments' sagittal angular velocities (the low-passed points' angles, differentiated). The hip's
proximal segment is the pelvis (its sagittal angle = − pelvis tilt).
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import pairwise

import numpy as np

from gaitlab.pipeline.clinical.cycles import GaitCycle
from gaitlab.pipeline.gait.axes import LabAxes
from gaitlab.pipeline.gait.contacts import Contact
from gaitlab.pipeline.gait.force_plates import PlateForces
from gaitlab.pipeline.kinematics.normalise import resample
from gaitlab.pipeline.kinematics.sagittal import to_sagittal_mm
from gaitlab.pipeline.kinetics.foot_grf import foot_grf_N
from gaitlab.pipeline.kinetics.leg_inverse_dynamics import lowpass, segment_angles_rad, unwrap_gaps
from gaitlab.pipeline.kinetics.window_moments import (
    CUTOFF_HZ,
    MomentInputs,
    foot_cop_mm,
    window_moments_Nm,
)

KINETIC_CHANNELS = (
    "hip_extensor_moment_Nm_kg",
    "knee_extensor_moment_Nm_kg",
    "ankle_plantarflexor_moment_Nm_kg",
    "hip_power_W_kg",
    "knee_power_W_kg",
    "ankle_power_W_kg",
)
CLINICAL_SIGN = {"ankle": -1.0, "knee": 1.0, "hip": -1.0}  # engine sign → extensor/plantarflexor +
MOMENT_NAMES = {
    "hip": "hip_extensor_moment_Nm_kg",
    "knee": "knee_extensor_moment_Nm_kg",
    "ankle": "ankle_plantarflexor_moment_Nm_kg",
}


@dataclass(frozen=True)
class LegInputs:
    """One leg over the whole trial: lab joint centres and what the recursion needs."""

    side: str
    time_s: np.ndarray  # (n_frames,)
    rate_hz: float
    points_lab_mm: dict[str, np.ndarray]  # "met", "ankle", "knee", "hip": (n_frames, 3) lab
    pelvis_tilt_deg: np.ndarray  # (n_frames,) clinical pelvis tilt
    axes: LabAxes
    floor_mm: float  # floor level along the lab vertical
    contacts: list[Contact]
    plates: tuple[PlateForces, ...]
    height_m: float
    mass_kg: float


def leg_cycle_kinetics(leg: LegInputs, cycle: GaitCycle, percent: np.ndarray) -> dict[str, np.ndarray]:
    """{KINETIC_CHANNELS: (len(percent),)} of one cycle of `leg` (module docstring)."""
    return leg_kinetics(leg, [cycle], [percent])[0]


def leg_kinetics(
    leg: LegInputs, cycles: list[GaitCycle], percents: list[np.ndarray]
) -> list[dict[str, np.ndarray]]:
    """`leg_cycle_kinetics` of several cycles of one leg at once (one filter and one spline per
    channel for all of them); a list of {KINETIC_CHANNELS: (len(percent),)} in `cycles` order."""
    times = [c.start_s + p / 100.0 * c.duration_s for c, p in zip(cycles, percents, strict=True)]
    stance = np.concatenate([t <= c.foot_off_s + 1e-9 for c, t in zip(cycles, times, strict=True)])
    targets_s = np.concatenate(times)
    sagittal = {name: to_sagittal_mm(p, leg.axes, 0.0, leg.floor_mm) for name, p in leg.points_lab_mm.items()}
    roles = {f"lead_{name}": sagittal[name] for name in ("met", "ankle", "knee")}  # this leg as "lead"
    roles["hip"] = sagittal["hip"]
    moment_inputs = MomentInputs(leg.time_s, leg.rate_hz, roles, leg.height_m, leg.mass_kg, CUTOFF_HZ)
    grf = leg.axes.to_sagittal(foot_grf_N(leg.side, targets_s, leg.contacts, leg.plates, stance))
    grf[~stance] = 0.0  # after toe-off: swing (the next stance starts at 100 %)
    cop = to_sagittal_mm(
        foot_cop_mm(leg.side, targets_s, leg.contacts, leg.plates), leg.axes, 0.0, leg.floor_mm
    )
    moments = window_moments_Nm(
        moment_inputs,
        {"lead": grf},
        {"lead": cop},
        lambda values: resample(leg.time_s, values, targets_s),
        roles=("lead",),
    )
    omega = _angular_velocities(leg, roles, targets_s)
    out = {}
    for joint, (distal, proximal) in {
        "ankle": ("foot", "tibia"),
        "knee": ("tibia", "femur"),
        "hip": ("femur", "pelvis"),
    }.items():
        moment_Nm = moments[f"lead_{joint}"]
        out[MOMENT_NAMES[joint]] = CLINICAL_SIGN[joint] * moment_Nm / leg.mass_kg
        out[f"{joint}_power_W_kg"] = moment_Nm * (omega[distal] - omega[proximal]) / leg.mass_kg
    bounds = np.cumsum([0] + [t.size for t in times])
    return [{name: values[a:b] for name, values in out.items()} for a, b in pairwise(bounds)]


def _angular_velocities(
    leg: LegInputs, roles: dict[str, np.ndarray], targets_s: np.ndarray
) -> dict[str, np.ndarray]:
    """Sagittal angular velocities (rad/s) of foot, tibia, femur and pelvis at `targets_s`, from the
    points low-passed as the moments' (contract segment angles: anticlockwise +)."""
    points_m = np.stack([roles[n] for n in ("lead_met", "lead_ankle", "lead_knee", "hip")], axis=1) / 1000.0
    theta = unwrap_gaps(segment_angles_rad(lowpass(points_m, leg.rate_hz, CUTOFF_HZ)))
    pelvis = -np.radians(lowpass(leg.pelvis_tilt_deg[:, None], leg.rate_hz, CUTOFF_HZ))
    angles = np.column_stack([theta, pelvis])
    rates = np.gradient(angles, 1.0 / leg.rate_hz, axis=0)
    at = resample(leg.time_s, rates, targets_s)
    return {name: at[:, i] for i, name in enumerate(("foot", "tibia", "femur", "pelvis"))}
