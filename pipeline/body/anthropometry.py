"""Segment masses, centres of mass and inertias from height and mass (thesis Appendix A.1, Table A.1).

    WINTER: dict[str, WinterRow]             Winter's table (Dempster data), thesis Table A.1 rows
                                             + the Rg about the ends (formulas.md §3)
    HEIGHT_FRACTIONS                         Winter Fig. 4.1 (thesis Fig. A.1) heights/lengths ÷ H
    segment_parameters(height_m, mass_kg, lengths_m=None) -> {"foot","tibia","femur","hat": Segment}
    hat_cm_above_hip_mm(height_mm, hip_height_mm=None) -> float
    lengths_from_static(joint_centres, axes, floor_mm, height_mm=None) -> dict[str, float] (m)

Conventions of `gaitlab.pipeline.dynamics.chain_model.Segment`: `d_m` is the CM distance from the segment's
DISTAL joint (the end nearer the ground in the stance chain): foot from MET, tibia from the ankle,
femur from the knee, HAT from the hip. `I_kgm2` is about the CM: m·(Rg_cm·l)².

What the thesis did for the HAT (checked against its own tables for H = 1.8 m, M = 80 kg):
Table 3.1 has l = 0.85 m = H − hip height (0.530H), d = 0.32 m = 0.374·l; Tables 4.2–4.4 have
l = 0.90 m (H − the 0.90 m hip of that chain), d = 0.337 m = 0.374·0.90, I = 10.809 = 54.24·(0.496·0.90)².
So the HAT runs from the hip to the top of the head (l = H − hip height) with its CM 0.374·l above
the hip; §6.3.7 takes the HAT CM "at the same x position as the combined hip joint and a y position
calculated using the static trial data and formulae from Winter": the static trial's hip height
gives l. (Winter's own HAT is greater trochanter → glenohumeral joint, 0.288H, CM 0.626 of it above
the hip: 0.180H, against the thesis's 0.374·0.470H = 0.176H, 2.5 % lower.)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gaitlab.pipeline.dynamics.chain_model import Segment
from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.gait.axes import LabAxes
from gaitlab.pipeline.kinematics.joint_centres import JointCentres


@dataclass(frozen=True)
class WinterRow:
    """One row of Winter's Table 4.1 (formulas.md §3); fractions of body mass / segment length."""

    definition: str
    mass_fraction: float
    cm_from_proximal: float
    cm_from_distal: float
    rg_cm: float
    rg_proximal: float
    rg_distal: float


WINTER: dict[str, WinterRow] = {
    "foot": WinterRow("lateral malleolus / head metatarsal II", 0.0145, 0.50, 0.50, 0.475, 0.690, 0.690),
    "shank": WinterRow("femoral condyles / medial malleolus", 0.0465, 0.433, 0.567, 0.302, 0.528, 0.643),
    "thigh": WinterRow("greater trochanter / femoral condyles", 0.100, 0.433, 0.567, 0.323, 0.540, 0.653),
    "foot_and_shank": WinterRow(
        "femoral condyles / medial malleolus", 0.061, 0.606, 0.394, 0.416, 0.735, 0.572
    ),
    "total_leg": WinterRow("greater trochanter / medial malleolus", 0.161, 0.447, 0.553, 0.326, 0.560, 0.650),
    "hat": WinterRow("greater trochanter / glenohumeral joint", 0.678, 0.626, 0.374, 0.496, 0.798, 0.621),
}

HEIGHT_FRACTIONS = {  # Winter Fig. 4.1 after Drillis & Contini (formulas.md §3)
    "hip_height": 0.530,
    "knee_height": 0.285,
    "ankle_height": 0.039,
    "shoulder_height": 0.818,
    "thigh": 0.245,
    "shank": 0.246,
    "foot_length": 0.152,
    "foot_height": 0.039,
}
# The chain's foot runs ankle → 1st metatarsal head (thesis §4.4.2). Without a measurement it is
# estimated from Fig. 4.1 as the hypotenuse of half the foot length and the ankle height:
# hypot(0.076, 0.039)·H = 0.0854H (0.154 m at 1.8 m; the thesis's Tables 4.2–4.4 use 0.150 m).
FOOT_ANKLE_TO_MET_FRACTION = float(
    np.hypot(HEIGHT_FRACTIONS["foot_length"] / 2, HEIGHT_FRACTIONS["ankle_height"])
)
HAT_CM_FRACTION_FROM_HIP = WINTER["hat"].cm_from_distal  # thesis: 0.374·l above the hip
_LENGTH_ALIASES = {"shank": "tibia", "thigh": "femur"}
_NOT_CHAIN_LENGTHS = ("toe", "hip_height")  # accepted in `lengths_m` (subject files, static), unused
_ROWS = {"foot": "foot", "tibia": "shank", "femur": "thigh", "hat": "hat"}
_CM_FROM_DISTAL = {
    "foot": 0.50,
    "tibia": WINTER["shank"].cm_from_distal,
    "femur": WINTER["thigh"].cm_from_distal,
    "hat": HAT_CM_FRACTION_FROM_HIP,
}


def hat_length_mm(height_mm: float, hip_height_mm: float | None = None) -> float:
    """Hip to top of the head: H − hip height (static trial's, else 0.530H), as the thesis's tables."""
    hip = HEIGHT_FRACTIONS["hip_height"] * height_mm if hip_height_mm is None else hip_height_mm
    if not 0.3 * height_mm <= hip <= 0.7 * height_mm:
        raise GaitlabError(
            f"hip height {hip:.0f} mm is implausible for a height of {height_mm:.0f} mm "
            "(expected 30–70 % of it): check the height and the floor level"
        )
    return float(height_mm - hip)


def hat_cm_above_hip_mm(height_mm: float, hip_height_mm: float | None = None) -> float:
    """HAT CM height above the (mean) hip centre, thesis §6.3.7/§6.3.8 and Table A.1: 0.374·(H − hip).

    The HAT CM is taken at the hip's x (sagittal) and this far above it. `hip_height_mm` is the
    static trial's hip-centre height above the floor; without it Winter's 0.530H is used.
    """
    _check_positive(height_mm=height_mm)
    return HAT_CM_FRACTION_FROM_HIP * hat_length_mm(height_mm, hip_height_mm)


def default_lengths_m(height_m: float) -> dict[str, float]:
    """Segment lengths from height fractions (formulas.md §3); see FOOT_ANKLE_TO_MET_FRACTION."""
    return {
        "foot": FOOT_ANKLE_TO_MET_FRACTION * height_m,
        "tibia": HEIGHT_FRACTIONS["shank"] * height_m,
        "femur": HEIGHT_FRACTIONS["thigh"] * height_m,
        "hat": (1.0 - HEIGHT_FRACTIONS["hip_height"]) * height_m,
    }


def segment_parameters(
    height_m: float, mass_kg: float, lengths_m: dict[str, float] | None = None
) -> dict[str, Segment]:
    """Foot, tibia, femur and HAT `Segment`s after Winter (thesis Table A.1); e_m = 0.

    m = mass fraction · M; d = CM-from-distal fraction · l (foot 0.5, tibia 0.567, femur 0.567,
    HAT 0.374 above the hip); I = m·(Rg_cm·l)². `lengths_m` (keys foot/tibia/femur/hat, metres)
    override the height-fraction defaults key by key (measured, or `lengths_from_static`); shank
    and thigh are accepted for tibia and femur; toe and hip_height are accepted and not used.
    """
    _check_positive(height_m=height_m, mass_kg=mass_kg)
    if not 0.5 <= height_m <= 2.6:
        raise GaitlabError(f"height {height_m} m is outside 0.5–2.6 m: give the height in metres")
    lengths = default_lengths_m(height_m)
    for name, value in (lengths_m or {}).items():
        name = _LENGTH_ALIASES.get(name, name)
        if name in _NOT_CHAIN_LENGTHS:
            continue
        if name not in lengths:
            raise GaitlabError(f"unknown segment length {name!r}; use {', '.join(lengths)}")
        _check_positive(**{f"{name} length": value})
        lengths[name] = float(value)
    segments = {}
    for name, row_name in _ROWS.items():
        row, length = WINTER[row_name], lengths[name]
        mass = row.mass_fraction * mass_kg
        segments[name] = Segment(
            name=name,
            m_kg=mass,
            d_m=_CM_FROM_DISTAL[name] * length,
            e_m=0.0,
            l_m=length,
            I_kgm2=mass * (row.rg_cm * length) ** 2,
        )
    return segments


def lengths_from_static(
    joint_centres: JointCentres, axes: LabAxes, floor_mm: float, height_mm: float | None = None
) -> dict[str, float]:
    """Segment lengths (m) from a static trial's joint centres: medians over frames, mean of the sides.

    femur = |hip − knee|, tibia = |knee − ankle|, foot = |ankle − met|, measured in the sagittal
    plane of `axes` (the chain is planar, and without medial markers the knee/ankle centres are
    projections: a 3-D distance would mix in the marker's medio-lateral offset). For a static
    trial take `axes` from `gaitlab.pipeline.kinematics.pelvis.facing_axes` (a standing subject does not travel).
    With `height_mm`, hat = H − the mean hip centre's height above `floor_mm` (`hat_length_mm`).
    Also returns `hip_height`.
    """
    pairs = {"femur": ("hip", "knee"), "tibia": ("knee", "ankle"), "foot": ("ankle", "met")}
    lengths: dict[str, float] = {}
    for name, (a, b) in pairs.items():
        per_side = [
            np.nanmedian(np.linalg.norm(axes.to_sagittal(points[a] - points[b]), axis=1))
            for points in joint_centres.by_side.values()
        ]
        value = float(np.nanmean(per_side)) if np.isfinite(per_side).any() else np.nan
        if not np.isfinite(value):
            raise GaitlabError(f"the static trial never shows both ends of the {name}; check its markers")
        lengths[name] = value / 1000.0
    hips = np.stack([points["hip"] for points in joint_centres.by_side.values()]).mean(axis=0)
    hip_height_mm = float(np.nanmedian(hips @ axes.vertical_unit) - floor_mm)
    lengths["hip_height"] = hip_height_mm / 1000.0
    if height_mm is not None:
        lengths["hat"] = hat_length_mm(height_mm, hip_height_mm) / 1000.0
    return lengths


def _check_positive(**values: float) -> None:
    for name, value in values.items():
        if value is None or not np.isfinite(value) or value <= 0:
            raise GaitlabError(f"{name.replace('_', ' ')} must be a positive number, got {value}")
