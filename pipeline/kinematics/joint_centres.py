"""Knee, ankle and foot points of each leg, in the lab frame (thesis §6.3.7).

    joint_centres_mm(markers, hips, axes) -> JointCentres

Thesis §6.3.7: "The knee and ankle joint centre calculations were much simpler. The mean of the
lateral and medial markers' coordinates, for the respective leg and joint, were taken." Here:
- knee = (KNE + KNM)/2, ankle = (ANK + MED)/2 in the frames where both markers are seen;
- otherwise (Plug-in Gait files have no medial markers) the lateral marker projected into that
  leg's sagittal plane: the plane spanned by the progression and vertical axes through the median
  medio-lateral position of the same side's hip centre. Only the medio-lateral coordinate changes,
  so the sagittal coordinates are the lateral marker's own; a warning says so (PiG places KNE/ANK
  on the flexion axis, so the sagittal error is the marker's offset from the axis, a few mm);
- met = MT1 when the file has it, else TOE (Plug-in Gait TOE sits on the 2nd metatarsal head);
  heel = HEE; toe = TOE, else MT1, else MT5 (`markers.forefoot_names`); hip = the side's hip
  centre.
A marker set with no medial marker at all (Plug-in Gait, Helen Hayes, …) gets ONE info line, not
one warning per joint; a set with some medial markers gets a warning for each joint that lacks one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.gait.axes import LabAxes
from gaitlab.pipeline.kinematics.hip_centres import HipCentres
from gaitlab.pipeline.kinematics.markers import FOREFOOT_ORDER, MarkerSet, forefoot_names

SIDES = {"left": "L", "right": "R"}
MEDIAL = ("LKNM", "RKNM", "LMED", "RMED")
NO_MEDIAL_INFO = (
    "info: this marker set has no medial knee or ankle markers; each knee and ankle "
    "centre is the lateral marker projected into its leg's sagittal plane"
)
POINTS = ("hip", "knee", "ankle", "met", "heel", "toe")


@dataclass(frozen=True)
class JointCentres:
    by_side: dict[str, dict[str, np.ndarray]]  # "left"|"right" → POINTS name → (n_frames, 3) lab
    warnings: tuple[str, ...] = ()


def medio_lateral_unit(axes: LabAxes) -> np.ndarray:
    """(3,) lab unit vector pointing to the subject's left: up × forward."""
    return np.cross(axes.vertical_unit, axes.progression_unit)


def project_to_leg_plane(points_mm: np.ndarray, hip_mm: np.ndarray, axes: LabAxes) -> np.ndarray:
    """(n, 3) points moved along the medio-lateral axis into the plane through the hip's median ML."""
    lateral = medio_lateral_unit(axes)
    hip_ml = np.nanmedian(hip_mm @ lateral) if np.isfinite(hip_mm).any() else np.nan
    if not np.isfinite(hip_ml):
        return points_mm.copy()
    return points_mm - np.outer(points_mm @ lateral - hip_ml, lateral)


def _joint(
    markers: MarkerSet, lateral: str, medial: str, hip_mm: np.ndarray, axes: LabAxes, warnings: list[str]
) -> np.ndarray:
    outer = markers.get(lateral)
    projected = project_to_leg_plane(outer, hip_mm, axes)
    if not markers.has(medial):
        if any(markers.has(name) for name in MEDIAL):
            warnings.append(
                f"{lateral}: no medial marker ({medial}); the joint centre is the "
                "lateral marker projected into the leg's sagittal plane"
            )
        return projected
    inner = markers.positions_mm[medial]
    both = np.all(np.isfinite(outer), axis=1) & np.all(np.isfinite(inner), axis=1)
    centre = np.where(both[:, None], (outer + inner) / 2.0, projected)
    fallback = int((~both & np.all(np.isfinite(outer), axis=1)).sum())
    if fallback:
        warnings.append(
            f"{lateral}/{medial}: the medial marker is missing in {fallback} frame(s); "
            f"there the joint centre is the lateral marker projected into the sagittal plane"
        )
    return centre


def joint_centres_mm(markers: MarkerSet, hips: HipCentres, axes: LabAxes) -> JointCentres:
    """Hip, knee, ankle, met, heel and toe of each leg, (n_frames, 3) lab frame (module docstring)."""
    warnings: list[str] = [] if any(markers.has(name) for name in MEDIAL) else [NO_MEDIAL_INFO]
    by_side: dict[str, dict[str, np.ndarray]] = {}
    for side, s in SIDES.items():
        hip = getattr(hips, side)
        toe_name, met_name = forefoot_names(markers, s)
        if toe_name is None or met_name is None:
            raise GaitlabError(
                f"the {side} foot has no forefoot marker ({', '.join(s + b for b in FOREFOOT_ORDER)}); "
                "name the file's label with --markers MAP.json"
            )
        by_side[side] = {
            "hip": hip,
            "knee": _joint(markers, s + "KNE", s + "KNM", hip, axes, warnings),
            "ankle": _joint(markers, s + "ANK", s + "MED", hip, axes, warnings),
            "met": markers.get(met_name or s + "MT1"),
            "heel": markers.positions_mm.get(s + "HEE", np.full_like(hip, np.nan)),
            "toe": markers.get(toe_name or s + "TOE"),
        }
    return JointCentres(by_side=by_side, warnings=tuple(warnings))
