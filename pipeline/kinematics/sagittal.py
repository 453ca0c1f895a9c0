"""Sagittal-plane kinematics in the contract's frame: joint centres and segment angles.

    floor_height_mm(trial, axes, markers=None) -> FloorLevel
    sagittal_origin_x_mm(heel_mm, axes, start_frame) -> float
    to_sagittal_mm(points_mm, axes, origin_x_mm, floor_mm) -> (..., 2)
    sagittal_joint_centres(centres, lead_side, axes, origin_x_mm, floor_mm, hat_above_hip_mm,
                           frames=slice(None)) -> {name: (n, 2)}
    segment_angle_deg(distal_xy, proximal_xy) -> (n,)
    segment_angles_deg(joint_centres_xy) -> {segment name: (n,)}

The sagittal frame (contracts.md): x = component along the progression, origin at the lead heel
marker at the window start; y = component along the vertical, 0 at the floor. The floor is the
force-plate surface (mean vertical coordinate of the plates' corners) when the file gives corners,
else the lowest foot marker (1st percentile of the heel/toe/MT markers' heights, robust to a stray
sample) minus a marker radius (7 mm, 14 mm markers); `FloorLevel.source` says which.

Segment angle (contract, thesis Eq. 6.9 with the sign fixed by the contract):
theta = degrees(atan2(-(x_prox - x_dist), y_prox - y_dist)), from the vertical, anticlockwise
positive with progression to the right: a shank leaning forward (knee ahead of ankle) is negative.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.gait.axes import LabAxes
from gaitlab.pipeline.io.trial import Trial
from gaitlab.pipeline.kinematics.joint_centres import JointCentres
from gaitlab.pipeline.kinematics.markers import MarkerSet

MARKER_RADIUS_MM = 7.0
FOOT_MARKERS = ("LHEE", "RHEE", "LTOE", "RTOE", "LMT1", "RMT1", "LMT5", "RMT5")
# segment → (distal point, proximal point), contract names
SEGMENTS: dict[str, tuple[str, str]] = {
    "lead_foot": ("lead_met", "lead_ankle"),
    "lead_tibia": ("lead_ankle", "lead_knee"),
    "lead_femur": ("lead_knee", "hip"),
    "hat": ("hip", "hat_cm"),
    "trail_femur": ("trail_knee", "hip"),
    "trail_tibia": ("trail_ankle", "trail_knee"),
    "trail_foot": ("trail_met", "trail_ankle"),
}
JOINT_CENTRE_NAMES = (
    "lead_met",
    "lead_ankle",
    "lead_knee",
    "hip",
    "trail_knee",
    "trail_ankle",
    "trail_met",
    "hat_cm",
)


@dataclass(frozen=True)
class FloorLevel:
    height_mm: float  # lab coordinate along the vertical axis (axes.vertical_unit) of the floor
    source: str  # "force_plate_corners" | "lowest_foot_marker"


def segment_angle_deg(distal_xy: np.ndarray, proximal_xy: np.ndarray) -> np.ndarray:
    """(n,) angle of the distal→proximal axis from the vertical, contract formula; inputs (n, 2)."""
    distal, proximal = np.asarray(distal_xy, float), np.asarray(proximal_xy, float)
    return np.degrees(np.arctan2(-(proximal[..., 0] - distal[..., 0]), proximal[..., 1] - distal[..., 1]))


def floor_height_mm(
    trial: Trial, axes: LabAxes, markers: MarkerSet | None = None, marker_radius_mm: float = MARKER_RADIUS_MM
) -> FloorLevel:
    """Floor level along the lab vertical (module docstring): plate corners, else lowest foot marker."""
    corners = [np.asarray(p.corners_mm, float) for p in trial.plates if p.corners_mm is not None]
    corners = [c for c in corners if c.shape == (4, 3) and np.isfinite(c).all()]
    if corners:
        return FloorLevel(float(np.mean(np.concatenate(corners) @ axes.vertical_unit)), "force_plate_corners")
    positions = markers.positions_mm if markers is not None else {}
    per_marker = [positions[n] @ axes.vertical_unit for n in FOOT_MARKERS if n in positions]
    heights = np.concatenate(per_marker) if per_marker else np.array([])
    heights = heights[np.isfinite(heights)]
    if heights.size == 0:
        raise GaitlabError(
            "cannot find the floor: the file has no force-plate corners and no heel/toe "
            "markers were seen; check the foot marker labels (--markers MAP.json)"
        )
    return FloorLevel(float(np.percentile(heights, 1.0) - marker_radius_mm), "lowest_foot_marker")


def sagittal_origin_x_mm(heel_mm: np.ndarray, axes: LabAxes, start_frame: int) -> float:
    """Progression coordinate of the lead heel marker at `start_frame` (nearest seen frame if a gap)."""
    along = np.asarray(heel_mm, float) @ axes.progression_unit
    valid = np.flatnonzero(np.isfinite(along))
    if valid.size == 0:
        raise GaitlabError("the lead heel marker is never seen: the sagittal origin cannot be placed")
    return float(along[valid[np.argmin(np.abs(valid - start_frame))]])


def to_sagittal_mm(points_mm: np.ndarray, axes: LabAxes, origin_x_mm: float, floor_mm: float) -> np.ndarray:
    """(..., 3) lab points → (..., 2) [x along progression − origin_x, y along vertical − floor]."""
    xy = axes.to_sagittal(np.asarray(points_mm, float))
    return xy - np.array([origin_x_mm, floor_mm])


def sagittal_joint_centres(
    centres: JointCentres,
    lead_side: str,
    axes: LabAxes,
    origin_x_mm: float,
    floor_mm: float,
    hat_above_hip_mm: float,
    frames: slice = slice(None),
) -> dict[str, np.ndarray]:
    """Contract joint centres {name: (n, 2)} from `JointCentres` (lab) over `frames`.

    hip = mean of the left and right hip centres (bilateral symmetry, thesis §6.3.7); hat_cm = the
    hip raised by `hat_above_hip_mm` (`gaitlab.pipeline.body.anthropometry.hat_cm_above_hip_mm`).
    """
    if lead_side not in ("left", "right"):
        raise GaitlabError(f"lead side must be 'left' or 'right', got {lead_side!r}")
    trail_side = "right" if lead_side == "left" else "left"
    by_side = centres.by_side

    def sag(points: np.ndarray) -> np.ndarray:
        return to_sagittal_mm(points[frames], axes, origin_x_mm, floor_mm)

    hip = sag((by_side["left"]["hip"] + by_side["right"]["hip"]) / 2.0)
    out = {"hip": hip, "hat_cm": hip + np.array([0.0, hat_above_hip_mm])}
    for role, side in (("lead", lead_side), ("trail", trail_side)):
        for point in ("met", "ankle", "knee"):
            out[f"{role}_{point}"] = sag(by_side[side][point])
    return {name: out[name] for name in JOINT_CENTRE_NAMES}


def segment_angles_deg(joint_centres_xy: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """{segment: (n,) deg} for the contract's seven segments from `sagittal_joint_centres` output."""
    return {
        name: segment_angle_deg(joint_centres_xy[distal], joint_centres_xy[proximal])
        for name, (distal, proximal) in SEGMENTS.items()
    }
