"""Sagittal joint angles in clinical convention (Plug-in Gait / Polygon signs), per frame and side.

    pelvis tilt        the pelvis's superior axis against the lab vertical, in the lab's sagittal
                       plane; anterior tilt +
    hip flexion        the thigh (hip → knee) against the pelvis, in the PELVIS's sagittal plane;
                       flexion +  (relative to the pelvis, not to the vertical or the trunk)
    knee flexion       the shank (knee → ankle) against the thigh; flexion +
    ankle dorsiflexion the foot's long axis (heel → toe) against the perpendicular to the shank;
                       dorsiflexion +, plantarflexion −

Each angle is the first (flexion) angle of a flexion-first Cardan sequence of the distal segment
relative to the proximal one: rotating about the proximal segment's medio-lateral axis first, the
later rotations (ab/adduction, axial rotation) only tilt the distal long axis out of the proximal
sagittal plane, so the flexion angle is exactly the angle of the distal long axis PROJECTED into
that plane. The plane's normal is the pelvis's medio-lateral axis (ISB pelvis frame,
`gaitlab.pipeline.kinematics.pelvis.pelvis_frame`), made orthogonal to the proximal segment's long
axis for the knee (thigh) and the ankle (shank). Pelvis tilt is likewise exact for a tilt-first
sequence relative to the walking direction. No trunk angle: without trunk markers it would be an
assumption, not a measurement.
"""

from __future__ import annotations

import numpy as np

ANGLE_CHANNELS = ("pelvis_tilt_deg", "hip_flexion_deg", "knee_flexion_deg", "ankle_dorsiflexion_deg")


def unit(vectors: np.ndarray) -> np.ndarray:
    """Rows scaled to length 1 (NaN where a row is 0 or NaN)."""
    with np.errstate(invalid="ignore", divide="ignore"):
        norm = np.linalg.norm(vectors, axis=-1, keepdims=True)
        return np.where(norm > 1e-9, vectors / norm, np.nan)


def signed_angle_deg(a: np.ndarray, b: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """(n,) angle from a to b (n, 3) about `normal` (n, 3) or (3,), right-handed, after projecting
    both into the plane ⟂ normal; (−180, 180]."""
    normal = unit(np.broadcast_to(normal, np.shape(a)))
    a_in = a - np.sum(a * normal, axis=-1, keepdims=True) * normal
    b_in = b - np.sum(b * normal, axis=-1, keepdims=True) * normal
    sine = np.sum(normal * np.cross(a_in, b_in), axis=-1)
    return np.degrees(np.arctan2(sine, np.sum(a_in * b_in, axis=-1)))


def _orthogonal(normal: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """`normal` with its component along `axis` removed (the segment's own medio-lateral axis)."""
    along = unit(axis)
    return unit(normal - np.sum(normal * along, axis=-1, keepdims=True) * along)


def clinical_angles_deg(
    pelvis_rotation: np.ndarray,
    points_mm: dict[str, np.ndarray],
    lab_up: np.ndarray,
    lab_forward: np.ndarray,
    side: str,
) -> dict[str, np.ndarray]:
    """{ANGLE_CHANNELS: (n_frames,) deg} of one leg (module docstring).

    `pelvis_rotation` (n, 3, 3): columns anterior, superior, right (lab); `points_mm`: that leg's
    "hip", "knee", "ankle" (joint centres) and "heel", "toe" (n, 3) lab, optionally "thigh_right" and "shank_right": those segments' own
    medio-lateral axes (n, 3) pointing to the subject's right (default: the pelvis's); `lab_up`, `lab_forward` (3,)
    units (vertical, progression). Pelvis tilt does not depend on `side`.
    """
    superior, right = pelvis_rotation[..., 1], pelvis_rotation[..., 2]
    lab_right = np.cross(lab_forward, lab_up)
    tilt = -signed_angle_deg(np.broadcast_to(lab_up, superior.shape), superior, lab_right)
    hip, knee, ankle = points_mm["hip"], points_mm["knee"], points_mm["ankle"]
    thigh, shank = knee - hip, ankle - knee  # both pointing down the leg
    foot = points_mm["toe"] - points_mm["heel"]  # pointing forward
    thigh_right = points_mm.get("thigh_right", right)
    shank_right = points_mm.get("shank_right", right)
    hip_flexion = signed_angle_deg(-superior, thigh, right)
    knee_flexion = -signed_angle_deg(thigh, shank, _orthogonal(thigh_right, thigh))
    dorsiflexion = signed_angle_deg(shank, foot, _orthogonal(shank_right, shank)) - 90.0
    return {
        "pelvis_tilt_deg": tilt,
        "hip_flexion_deg": hip_flexion,
        "knee_flexion_deg": knee_flexion,
        "ankle_dorsiflexion_deg": dorsiflexion,
    }
