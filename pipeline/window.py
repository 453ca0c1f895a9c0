"""The analysed half cycle as document channels: `sagittal`, `normalised`, body weight, speed.

Inputs are the products of the earlier steps (`WindowInputs`); this module only selects the window's
marker frames, puts the joint centres in the contract's sagittal frame (`gaitlab.pipeline.kinematics.sagittal`, thesis
§6.3.7), adds the GRF per foot in % body weight (`gaitlab.pipeline.kinetics.foot_grf`) and resamples every channel to
0…50 % in 51 points (`gaitlab.pipeline.kinematics.normalise`, thesis §6.3.7: "normalised and interpolated to cover from
0 % to 50 % of a gait cycle, in 1 % steps"): kinematics with the not-a-knot cubic; the GRF is
taken straight from the analog samples at the 51 target times (no interpolation across contact).

Height and mass are `WindowInputs.size` (`gaitlab.pipeline.body.subject_size`: the caller's, else the files').
HAT CM (thesis §6.3.7, App. A.1): the hip's x, `hat_cm_above_hip_mm(height, static hip height)`
above the hip; without the subject's height hat_cm and the hat angle are null (a warning says so).

Plate-vs-weight check (`body_weight.grf_mean_vertical_percent_bw`): the mean total vertical GRF
over the half cycle in % of the body weight used. The half cycle (foot contact to the other foot's
contact) is one period of steady walking, so the vertical momentum is the same at both ends and
the mean vertical GRF is the body weight: outside `WEIGHT_CHECK_PERCENT` a warning points at the
mass, the plates' calibration or unsteady walking. The GRF is not rescaled.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from gaitlab.pipeline.body.anthropometry import hat_cm_above_hip_mm
from gaitlab.pipeline.body.subject_size import SubjectSize
from gaitlab.pipeline.documents.trial import (
    BodyWeightDoc,
    Filter,
    GrfDoc,
    GrfSideDoc,
    NormalisedDoc,
    SagittalDoc,
    numbers_json,
    points_json,
)
from gaitlab.pipeline.gait.axes import LabAxes
from gaitlab.pipeline.gait.contacts import Contact
from gaitlab.pipeline.gait.force_plates import PlateForces
from gaitlab.pipeline.gait.half_cycle import HalfCycle
from gaitlab.pipeline.io.trial import Trial
from gaitlab.pipeline.kinematics.hip_centres import hip_centres_mm
from gaitlab.pipeline.kinematics.joint_centres import JointCentres
from gaitlab.pipeline.kinematics.markers import MarkerSet
from gaitlab.pipeline.kinematics.normalise import normalise_half_cycle
from gaitlab.pipeline.kinematics.pelvis import pelvis_dimensions
from gaitlab.pipeline.kinematics.sagittal import (
    floor_height_mm,
    sagittal_joint_centres,
    sagittal_origin_x_mm,
    segment_angles_deg,
)
from gaitlab.pipeline.kinetics.foot_grf import BodyWeight, body_weight, foot_grf_N
from gaitlab.pipeline.kinetics.window_moments import FILTER_KIND, DocumentMoments, document_moments

N_POINTS = 51
WEIGHT_CHECK_PERCENT = (95.0, 105.0)
WEIGHT_SOURCES = {
    "subject": "the subject's mass given to processing",
    "trial": "the trial file's mass",
    "static": "the static trial's mass",
    "single_support_force": "estimated from the single-support force",
}


@dataclass(frozen=True)
class WindowInputs:
    trial: Trial
    static: tuple[Trial, MarkerSet] | None  # the static trial and its markers, or None
    markers: MarkerSet  # of the walking trial
    axes: LabAxes
    cycle: HalfCycle
    joints: JointCentres  # lab frame
    contacts: list[Contact]
    plates: tuple[PlateForces, ...]
    floor_mm: float | None  # plate surface along up, None without plates
    pelvis_centre_mm: np.ndarray | None
    hip_method: str = "harrington"
    leg_length_mm: float | None = None  # for Davis hips in the static trial
    size: SubjectSize = field(default_factory=SubjectSize)  # the height and mass to use, with their sources


@dataclass(frozen=True)
class WindowDocument:
    sagittal: SagittalDoc
    normalised: NormalisedDoc
    body_weight: BodyWeightDoc | None
    speed_m_s: float | None
    cadence_steps_min: float
    warnings: list[str]
    moments_filter: Filter | None = None  # the low-pass the joint moments used


def _origin_point(inputs: WindowInputs, warnings: list[str]) -> np.ndarray:
    """The lead heel marker (contract: the sagittal origin); the lead ankle when the trial has no
    seen heel marker (a warning says so: x is then measured from the ankle)."""
    lead = inputs.joints.by_side[inputs.cycle.lead_side]
    if np.isfinite(lead["heel"]).all(axis=1).any():
        return lead["heel"]
    warnings.append(
        "no heel marker: the sagittal origin is the lead ankle centre at the start of "
        "the half cycle, not the heel"
    )
    return lead["ankle"]


def window_document(inputs: WindowInputs) -> WindowDocument:
    """Sagittal and normalised channels of the half cycle (module docstring)."""
    cycle, axes, time_s = inputs.cycle, inputs.axes, inputs.trial.time_s
    warnings: list[str] = []
    frames = np.flatnonzero((time_s >= cycle.start_s - 1e-6) & (time_s <= cycle.end_s + 1e-6))
    floor = inputs.floor_mm
    if floor is None:
        level = floor_height_mm(inputs.trial, axes, inputs.markers)
        floor = level.height_mm
        warnings.append(f"floor level from {level.source.replace('_', ' ')} (no plate surface)")
    origin_x = sagittal_origin_x_mm(_origin_point(inputs, warnings), axes, frames[0])
    hat_above = _hat_above_hip_mm(inputs, floor, warnings)
    points = _joint_centres(inputs, origin_x, floor, hat_above)  # all frames
    angles = _angles(points)
    grf, weight = _grf_percent_bw(inputs, time_s[frames], warnings)
    sagittal = _channels(
        {n: xy[frames] for n, xy in points.items()}, {n: a[frames] for n, a in angles.items()}, grf
    )
    targets_s = cycle.start_s + np.linspace(0.0, 1.0, N_POINTS) * (cycle.end_s - cycle.start_s)
    grf_targets, _ = _grf_percent_bw(inputs, targets_s, [], weight)
    mean_vertical = _mean_vertical_percent_bw(grf_targets, weight, warnings)
    normalised = _normalised(time_s, points, angles, grf_targets, cycle)
    moments = _moments(inputs, points, frames, targets_s, grf, grf_targets, weight, origin_x, floor, warnings)
    sagittal["joint_moments_Nm"], normalised["joint_moments_Nm"] = moments.sagittal, moments.normalised
    return WindowDocument(
        sagittal=SagittalDoc(time_s=time_s[frames].tolist(), **sagittal),
        normalised=NormalisedDoc(percent=np.linspace(0.0, 50.0, N_POINTS).tolist(), **normalised),
        body_weight=None
        if weight is None
        else BodyWeightDoc(
            newton=weight.newton, source=weight.source, grf_mean_vertical_percent_bw=mean_vertical
        ),
        speed_m_s=_speed_m_s(inputs.pelvis_centre_mm, frames, time_s, axes),
        cadence_steps_min=60.0 / (cycle.end_s - cycle.start_s),
        warnings=warnings,
        moments_filter=None
        if moments.cutoff_hz is None
        else Filter(kind=FILTER_KIND, cutoff_hz=moments.cutoff_hz),
    )


def _moments(inputs, points, frames, targets_s, grf, grf_targets, weight, origin_x, floor, warnings):
    """Joint moments (gaitlab.pipeline.kinetics.window_moments); null without the GRF or the subject's size."""
    if weight is None:
        return DocumentMoments(None, None, None)
    found = document_moments(
        inputs, points, frames, targets_s, grf, grf_targets, weight, origin_x, floor, warnings
    )
    as_json = {name: numbers_json(v) for name, v in (found.sagittal or {}).items()}
    normal_json = {name: numbers_json(v) for name, v in (found.normalised or {}).items()}
    return DocumentMoments(as_json or None, normal_json or None, found.cutoff_hz)


def _joint_centres(inputs, origin_x, floor, hat_above) -> dict[str, np.ndarray]:
    lift = 0.0 if hat_above is None else hat_above
    points = sagittal_joint_centres(inputs.joints, inputs.cycle.lead_side, inputs.axes, origin_x, floor, lift)
    if hat_above is None:
        points["hat_cm"] = np.full_like(points["hip"], np.nan)
    return points


def _hat_above_hip_mm(inputs: WindowInputs, floor_mm: float, warnings: list[str]) -> float | None:
    """Winter/thesis HAT CM height above the hip; the static trial's hip height when given."""
    height = inputs.size.height_mm
    if not height:
        warnings.append(
            "no subject height (none given, none in the trial or its static trial): "
            "hat_cm and the hat segment angle are null"
        )
        return None
    hip_height = _static_hip_height_mm(inputs.static[1], inputs, floor_mm) if inputs.static else None
    return hat_cm_above_hip_mm(float(height), hip_height)


def _static_hip_height_mm(static_markers: MarkerSet, inputs: WindowInputs, floor_mm: float) -> float | None:
    hips = hip_centres_mm(
        static_markers,
        pelvis_dimensions(static_markers),
        method=inputs.hip_method,
        leg_length_mm=inputs.leg_length_mm,
    )
    heights = ((hips.left + hips.right) / 2.0) @ inputs.axes.vertical_unit
    return float(np.nanmedian(heights) - floor_mm) if np.isfinite(heights).any() else None


def _grf_percent_bw(
    inputs: WindowInputs, time_s: np.ndarray, warnings: list[str], weight: BodyWeight | None = None
):
    """{lead|trail: (n_times, 2) % BW} at `time_s` (inside the window) and the BodyWeight used
    (None: channels NaN); `weight` given → reuse it."""
    cycle, axes = inputs.cycle, inputs.axes
    trail_on = (time_s <= cycle.toe_off_s + 1e-6) | (time_s >= cycle.end_s - 1e-6)
    on_ground = {"lead": np.ones(time_s.size, dtype=bool), "trail": trail_on}
    sides = {"lead": cycle.lead_side, "trail": cycle.trail_side}
    force = {
        role: axes.to_sagittal(foot_grf_N(side, time_s, inputs.contacts, inputs.plates, on_ground[role]))
        for role, side in sides.items()
    }
    if weight is None:
        single = (time_s > cycle.toe_off_s) & (time_s < cycle.end_s)
        weight = body_weight(inputs.size, force["lead"][single, 1])
    if weight is None:
        warnings.append("no body weight (no subject mass, no single-support force): GRF null")
        return {role: np.full_like(f, np.nan) for role, f in force.items()}, None
    if weight.source == "single_support_force":
        warnings.append(
            f"body weight {weight.newton:.0f} N estimated as the mean vertical GRF in "
            "single support (no subject mass given, none in the trial or its static "
            "trial)"
        )
    if any(np.isnan(f).any() for f in force.values()):
        warnings.append(
            "part of the window's GRF is unknown (a foot off the plates or two feet on one plate): null there"
        )
    return {role: 100.0 * f / weight.newton for role, f in force.items()}, weight


def _mean_vertical_percent_bw(
    grf_targets: dict[str, np.ndarray], weight: BodyWeight | None, warnings: list[str]
) -> float | None:
    """Mean total vertical GRF over the half cycle in % BW (module docstring): over the normalised
    0 … 49 % (the 50 % point repeats 0 % of the next half cycle); None unless both feet's GRF is
    known at every point."""
    if weight is None:
        return None
    total = grf_targets["lead"][:-1, 1] + grf_targets["trail"][:-1, 1]
    if not np.isfinite(total).all():
        return None
    mean = float(total.mean())
    low, high = WEIGHT_CHECK_PERCENT
    if not low <= mean <= high:
        what = (
            "the subject's mass"
            if weight.source != "single_support_force"
            else "the body weight estimate (give the subject's mass)"
        )
        warnings.append(
            f"the plates' mean total vertical force over the half cycle is {mean:.1f} % of the body "
            f"weight used ({weight.newton:.0f} N, {WEIGHT_SOURCES[weight.source]}); in steady "
            "walking a half cycle is periodic, so it should be ~100 % (expected "
            f"{low:g}–{high:g} %): check {what}, the force plates' calibration, and whether the "
            "walk was steady (GRF not rescaled)"
        )
    return mean


def _angles(points: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    return segment_angles_deg(points)


def _channels(points, angles, grf) -> dict:
    return {
        "joint_centres_mm": {name: points_json(xy) for name, xy in points.items()},
        "segment_angles_deg": {name: numbers_json(a) for name, a in angles.items()},
        "grf_percent_bw": _grf_doc(grf),
    }


def _normalised(time_s, points, angles, grf_at_targets, cycle) -> dict:
    """Kinematics resampled (cubic, whole-trial data so 0 % and 50 % fall exactly on the events);
    the GRF was evaluated directly at the 51 target times from the analog samples."""

    def norm(values):
        return normalise_half_cycle(time_s, values, cycle.start_s, cycle.end_s, N_POINTS)

    return _channels(
        {name: norm(xy) for name, xy in points.items()},
        {name: norm(a) for name, a in angles.items()},
        grf_at_targets,
    )


def _grf_doc(grf: dict[str, np.ndarray]) -> GrfDoc:
    return GrfDoc(
        **{role: GrfSideDoc(x=numbers_json(f[:, 0]), y=numbers_json(f[:, 1])) for role, f in grf.items()}
    )


def _speed_m_s(pelvis_mm, frames, time_s, axes) -> float | None:
    """Mean walking speed over the window from the pelvis centre's travel along progression."""
    if pelvis_mm is None:
        return None
    along = pelvis_mm[frames] @ axes.progression_unit
    valid = np.flatnonzero(np.isfinite(along))
    if valid.size < 2:
        return None
    first, last = valid[0], valid[-1]
    return float((along[last] - along[first]) / (time_s[frames][last] - time_s[frames][first]) / 1000.0)
