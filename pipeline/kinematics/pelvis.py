"""The pelvis: its anatomical frame per frame and its two dimensions (thesis §6.3.7, Eqs 6.1–6.6).

    posterior_pelvis_mm(markers) -> (n_frames, 3)   mid-PSIS (Eq. 6.2), else the sacral marker
    pelvis_frame(markers) -> PelvisFrame            ISB pelvis axes with the origin at mid-ASIS
    pelvis_dimensions(markers) -> PelvisDimensions  PW and PD, medians over frames
    facing_axes(markers, vertical) -> LabAxes       which lab axis a standing subject faces

Frame (Wu et al. 2002 ISB, as Harrington 2007 used it; formulas.md §1): origin O = mid-ASIS (Eq. 6.1);
z = unit(RASI − LASI), to the right; x = anterior, in the plane of the two ASIS and the posterior
point S, perpendicular to z: x = unit((O − S) − ((O − S)·z) z); y = z × x, superior. This is
right-handed. The thesis's own frame (x anterior, y to the right, z up; Eqs 6.3–6.5) has the same
axes in another order and is left-handed (README errata), so it is not used for the arithmetic.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.gait.axes import LabAxes
from gaitlab.pipeline.kinematics.markers import MarkerSet


@dataclass(frozen=True)
class PelvisDimensions:
    width_mm: float  # PW: distance between the ASIS marker centres
    depth_mm: float  # PD: mid-ASIS to mid-PSIS (or to the sacral marker)


@dataclass(frozen=True)
class PelvisFrame:
    origin_mm: np.ndarray  # (n_frames, 3) lab frame, mid-ASIS; NaN where a pelvis marker is missing
    rotation: np.ndarray  # (n_frames, 3, 3) columns = x (anterior), y (superior), z (right) in lab


def posterior_pelvis_mm(markers: MarkerSet) -> np.ndarray:
    """(n_frames, 3) mid-PSIS where both PSIS are seen, else the sacral marker (SACR/VSAC)."""
    if markers.has("LPSI") and markers.has("RPSI"):
        mid = (markers.positions_mm["LPSI"] + markers.positions_mm["RPSI"]) / 2.0
        if markers.has("SACR"):
            mid = np.where(np.isfinite(mid), mid, markers.positions_mm["SACR"])
        return mid
    if markers.has("SACR"):
        return markers.positions_mm["SACR"]
    raise GaitlabError(
        "the pelvis needs LPSI and RPSI or a sacral marker (SACR); none was found "
        "(map them with --markers MAP.json)"
    )


def _unit(vectors: np.ndarray) -> np.ndarray:
    with np.errstate(invalid="ignore", divide="ignore"):
        norm = np.linalg.norm(vectors, axis=-1, keepdims=True)
        return np.where(norm > 1e-9, vectors / norm, np.nan)


def pelvis_frame(markers: MarkerSet) -> PelvisFrame:
    """ISB pelvis frame per frame (module docstring); NaN rows where a marker is missing."""
    lasi, rasi = markers.get("LASI"), markers.get("RASI")
    origin = (lasi + rasi) / 2.0
    z = _unit(rasi - lasi)
    back_to_front = origin - posterior_pelvis_mm(markers)
    x = _unit(back_to_front - np.sum(back_to_front * z, axis=1, keepdims=True) * z)
    y = np.cross(z, x)
    return PelvisFrame(origin_mm=origin, rotation=np.stack([x, y, z], axis=2))


def pelvis_dimensions(markers: MarkerSet) -> PelvisDimensions:
    """PW = |RASI − LASI|, PD = |mid-ASIS − mid-PSIS| (or SACR), medians over the valid frames.

    Contract `pelvis`: no marker-radius correction (Harrington's PD/PW are between marker centres as
    the thesis used them, §6.3.7). Use the static trial when there is one (thesis: "a constant value
    calculated during the static trial").
    """
    lasi, rasi = markers.get("LASI"), markers.get("RASI")
    width = np.linalg.norm(rasi - lasi, axis=1)
    depth = np.linalg.norm((lasi + rasi) / 2.0 - posterior_pelvis_mm(markers), axis=1)
    valid = np.isfinite(width) & np.isfinite(depth)
    if not valid.any():
        raise GaitlabError(
            "no frame shows both ASIS markers and the posterior pelvis markers together; "
            "the pelvis width and depth cannot be measured (check the pelvis markers)"
        )
    pw, pd = float(np.median(width[valid])), float(np.median(depth[valid]))
    if not (100.0 <= pw <= 450.0 and 50.0 <= pd <= 300.0):
        raise GaitlabError(
            f"pelvis width {pw:.0f} mm / depth {pd:.0f} mm is not a human pelvis "
            "(expected about 200–300 / 120–200 mm): are the ASIS/PSIS labels swapped, or "
            "the positions not in mm? Check them or map the markers with --markers"
        )
    return PelvisDimensions(width_mm=pw, depth_mm=pd)


def facing_axes(markers: MarkerSet, vertical: str) -> LabAxes:
    """LabAxes for a trial without travel (a static trial): progression = the horizontal lab axis
    nearest the pelvis's median anterior axis (x of `pelvis_frame`), with its sign.

    Walking trials get their progression from pelvis travel (`gaitlab.pipeline.gait.axes.detect_lab_axes`); a
    subject standing still may face another lab axis than the one they later walk along (the
    PiG_Calibration3_FF static faces +x, its walking trial goes along +y).
    """
    anterior = pelvis_frame(markers).rotation[:, :, 0]
    anterior = anterior[np.isfinite(anterior).all(axis=1)]
    if anterior.size == 0:
        raise GaitlabError("no frame shows the pelvis markers: cannot tell which way the subject faces")
    direction = np.median(anterior, axis=0)
    direction[{"x": 0, "y": 1, "z": 2}[vertical[1]]] = 0.0
    index = int(np.argmax(np.abs(direction)))
    return LabAxes(vertical=vertical, progression=("+" if direction[index] >= 0 else "-") + "xyz"[index])
