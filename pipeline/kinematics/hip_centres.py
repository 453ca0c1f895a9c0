"""Hip joint centres from the pelvis markers: Harrington 2007 (default) and Davis 1991.

    hip_centres_mm(markers, pelvis, method="harrington", leg_length_mm=None) -> HipCentres

Both regressions give the centre in the pelvis frame (`gaitlab.pipeline.kinematics.pelvis.pelvis_frame`, ISB axes
x anterior, y superior, z right, origin mid-ASIS) and thesis Eq. 6.8 maps it to the lab:
H = O + R·h.

Harrington et al. 2007 PD/PW form — formulas.md §1, NOT thesis Eq. 6.7 (garbled; README errata):
    x = −0.24·PD − 9.9,  y = −0.30·PW − 10.9,  z = ±(0.33·PW + 7.3)  (+ right, − left), mm.

Davis et al. 1991 as in Plug-in Gait (formulas.md §2), PiG frame X anterior, Y left, Z up:
    C = 0.115·LL − 15.3, Xdis = 0.1288·LL − 48.56, aa = PW/2, θ = 0.5 rad, β = 0.314 rad,
    X = C·cosθ·sinβ − (Xdis + r)·cosβ,  Y = ∓(C·sinθ − aa) (right: C·sinθ − aa),
    Z = −C·cosθ·cosβ − (Xdis + r)·sinβ;   ISB: x = X, y = Z, z = −Y.
LL is the leg length (ASIS to medial malleolus): the caller passes the subject's measured value
(trial.subject); without it it is estimated from the markers (`estimated_leg_length_mm`), and
`HipCentres.leg_length_source` says which.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.kinematics.markers import MarkerSet
from gaitlab.pipeline.kinematics.pelvis import PelvisDimensions, pelvis_frame

DAVIS_THETA_RAD = 0.5  # Plug-in Gait constants (Davis 1991: 28.4°)
DAVIS_BETA_RAD = 0.314  # (Davis 1991: 18°)
METHODS = ("harrington", "davis")


@dataclass(frozen=True)
class HipCentres:
    left: np.ndarray  # (n_frames, 3) lab frame, NaN where pelvis markers are missing
    right: np.ndarray  # (n_frames, 3)
    method: str = "harrington"
    leg_length_mm: float | None = None  # Davis only
    leg_length_source: str | None = None

    @property
    def mean(self) -> np.ndarray:
        """(n_frames, 3) the one hip of the bilaterally symmetric model (contract `hip`)."""
        return (self.left + self.right) / 2.0


def harrington_pelvis_mm(pelvis: PelvisDimensions, side: str) -> np.ndarray:
    """(3,) hip centre in the ISB pelvis frame, Harrington 2007 PD/PW regression (formulas.md §1)."""
    sign = {"right": 1.0, "left": -1.0}[side]
    pw, pd = pelvis.width_mm, pelvis.depth_mm
    return np.array([-0.24 * pd - 9.9, -0.30 * pw - 10.9, sign * (0.33 * pw + 7.3)])


def davis_pelvis_mm(
    pelvis: PelvisDimensions, side: str, leg_length_mm: float, marker_radius_mm: float = 7.0
) -> np.ndarray:
    """(3,) hip centre in the ISB pelvis frame, Davis 1991 / Plug-in Gait (formulas.md §2)."""
    c = 0.115 * leg_length_mm - 15.3
    x_dis = 0.1288 * leg_length_mm - 48.56
    cos_t, sin_t = np.cos(DAVIS_THETA_RAD), np.sin(DAVIS_THETA_RAD)
    cos_b, sin_b = np.cos(DAVIS_BETA_RAD), np.sin(DAVIS_BETA_RAD)
    x_pig = c * cos_t * sin_b - (x_dis + marker_radius_mm) * cos_b
    y_right_pig = c * sin_t - pelvis.width_mm / 2.0  # PiG Y points left
    y_pig = y_right_pig if side == "right" else -y_right_pig
    z_pig = -c * cos_t * cos_b - (x_dis + marker_radius_mm) * sin_b
    return np.array([x_pig, z_pig, -y_pig])


def estimated_leg_length_mm(markers: MarkerSet) -> float:
    """ASIS → medial malleolus (LMED/RMED, else the lateral ankle marker) distance, median, mean of sides."""
    lengths = []
    for side in "LR":
        ankle = side + ("MED" if markers.has(side + "MED") else "ANK")
        if markers.has(side + "ASI") and markers.has(ankle):
            distance = np.linalg.norm(
                markers.positions_mm[side + "ASI"] - markers.positions_mm[ankle], axis=1
            )
            if np.isfinite(distance).any():
                lengths.append(float(np.nanmedian(distance)))
    if not lengths:
        raise GaitlabError(
            "the Davis hip centre needs the leg length: give it (subject leg length) "
            "or provide the ASIS and ankle markers"
        )
    return float(np.mean(lengths))


def hip_centres_mm(
    markers: MarkerSet,
    pelvis: PelvisDimensions,
    method: str = "harrington",
    leg_length_mm: float | None = None,
) -> HipCentres:
    """Left and right hip centres in the lab frame per frame (thesis Eq. 6.8 with the module's h)."""
    if method not in METHODS:
        raise GaitlabError(f"unknown hip-centre method {method!r}; use one of {', '.join(METHODS)}")
    frame = pelvis_frame(markers)
    source, davis_leg_mm = None, None  # the leg length only Davis uses
    if method == "davis":
        source = "given"
        if leg_length_mm is None:
            leg_length_mm, source = estimated_leg_length_mm(markers), "estimated from ASIS–malleolus markers"
        if not np.isfinite(leg_length_mm) or not 500.0 <= leg_length_mm <= 1300.0:
            raise GaitlabError(f"leg length {leg_length_mm} mm is implausible (expected 500–1300 mm)")
        davis_leg_mm = float(leg_length_mm)
    centres = {}
    for side in ("left", "right"):
        if davis_leg_mm is None:
            local = harrington_pelvis_mm(pelvis, side)
        else:
            local = davis_pelvis_mm(pelvis, side, davis_leg_mm)
        centres[side] = frame.origin_mm + np.einsum("nij,j->ni", frame.rotation, local)
    return HipCentres(
        left=centres["left"],
        right=centres["right"],
        method=method,
        leg_length_mm=davis_leg_mm,
        leg_length_source=source,
    )
