"""Lab axes of a trial: which lab axis is up and which way the subject walks.

`LabAxes` is shared by every step after reading; `detect_lab_axes` (plates' normals / gravity for
the vertical, pelvis travel for the progression) fills it.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.io.trial import PlateRecord, Trial
from gaitlab.pipeline.kinematics.markers import MarkerSet


@dataclass(frozen=True)
class LabAxes:
    vertical: str  # "+z", "-z", "+y", "-y", "+x" or "-x": the lab axis pointing up
    progression: str  # the lab axis (horizontal) along which the subject walks, with sign

    @property
    def vertical_unit(self) -> np.ndarray:
        """(3,) unit vector of the upward direction in lab coordinates."""
        return axis_unit(self.vertical)

    @property
    def progression_unit(self) -> np.ndarray:
        """(3,) unit vector of the walking direction in lab coordinates."""
        return axis_unit(self.progression)

    def to_sagittal(self, points_mm: np.ndarray) -> np.ndarray:
        """(..., 3) lab points → (..., 2) [along progression, up], no origin shift."""
        basis = np.stack([self.progression_unit, self.vertical_unit], axis=1)  # (3, 2)
        return points_mm @ basis


def axis_unit(axis: str) -> np.ndarray:
    """'+z' → (0, 0, 1), '-x' → (-1, 0, 0)."""
    sign = {"+": 1.0, "-": -1.0}[axis[0]]
    unit = np.zeros(3)
    unit["xyz".index(axis[1])] = sign
    return unit


# --- detection -------------------------------------------------------------------------------
# Pelvis markers give the direction of travel; foot markers the floor. Canonical names as in
# `gaitlab.pipeline.kinematics.markers` (a `MarkerSet` exposes `.positions_mm[name]`, (n_frames, 3) lab, NaN gaps).
PELVIS_NAMES = ("LASI", "RASI", "LPSI", "RPSI", "SACR")
FOOT_NAMES = ("LHEE", "RHEE", "LTOE", "RTOE", "LANK", "RANK", "LMT1", "RMT1")
_LOADED_N = 50.0  # a plate sample counts as loaded above this |force| (N)


def detect_lab_axes(trial: Trial, markers: MarkerSet | None = None) -> LabAxes:
    """Which lab axis points up and along which horizontal lab axis the subject walks.

    Vertical (thesis §6.3.3 lab set-up, but detected, never assumed): the lab axis along which the
    loaded plates' force is largest, pointing against the load on the plates; with no loaded plate,
    the axis that separates the pelvis markers (high) from the foot markers (low) best; with no
    named markers either, the axis of largest per-frame marker spread, the body's long axis.
    When plates and markers both speak and disagree on the sign, the markers win (the pelvis is
    always above the feet). Progression: the horizontal axis of largest pelvis travel, with its
    sign (marker centroid without named pelvis markers).

    `trial`: a `gaitlab.pipeline.io.trial.Trial`; `markers`: a `MarkerSet` (or anything with a
    `positions_mm` mapping) or None. Raises GaitlabError when there is nothing to decide from.
    """
    positions = dict(getattr(markers, "positions_mm", {}) or {})
    up = _vertical_from_plates(trial.plates)
    body_up = _vertical_from_body(positions)
    if up is None:
        up = body_up if body_up is not None else _vertical_from_spread(trial.markers_mm)
    elif body_up is not None and body_up[1] == up[1] and body_up[0] != up[0]:
        up = body_up
    if up is None:
        raise GaitlabError(
            "cannot tell which way is up: the trial has no loaded force plate and "
            "no usable markers; check that the file holds marker trajectories"
        )
    progression = _progression(trial.markers_mm, positions, "xyz".index(up[1]))
    if progression is None:
        raise GaitlabError(
            "cannot tell the walking direction: the pelvis markers have no two "
            "valid frames; check the marker labels (use --markers to map them)"
        )
    return LabAxes(vertical=up, progression=progression)


def _axis_name(index: int, sign: float) -> str:
    return ("+" if sign >= 0 else "-") + "xyz"[index]


def _vertical_from_plates(plates: Sequence[PlateRecord]) -> str | None:
    """Axis of the largest summed |load|; up is opposite to the load on the plates."""
    total = np.zeros(3)
    signed = np.zeros(3)
    for plate in plates:
        force = np.asarray(plate.force_N, dtype=float)
        if force.ndim != 2 or force.shape[1] != 3:
            continue
        loaded = np.linalg.norm(np.nan_to_num(force), axis=1) > _LOADED_N
        if loaded.sum() < 10:
            continue
        total += np.nansum(np.abs(force[loaded]), axis=0)
        signed += np.nansum(force[loaded], axis=0)
    if not total.any():
        return None
    index = int(np.argmax(total))
    return _axis_name(index, -signed[index])


def _vertical_from_body(positions: Mapping[str, np.ndarray]) -> str | None:
    """Axis along which the pelvis markers sit furthest above the foot markers (median)."""
    pelvis = [positions[n] for n in PELVIS_NAMES if n in positions]
    feet = [positions[n] for n in FOOT_NAMES if n in positions]
    if not pelvis or not feet:
        return None
    gap = np.nanmedian(np.concatenate(pelvis), axis=0) - np.nanmedian(np.concatenate(feet), axis=0)
    if not np.all(np.isfinite(gap)):
        return None
    index = int(np.argmax(np.abs(gap)))
    return _axis_name(index, gap[index])


def _vertical_from_spread(markers_mm: np.ndarray) -> str | None:
    """Body's long axis = largest per-frame marker spread; up = towards the sparse (upper) end.

    Sign heuristic: the feet crowd many markers near the floor, so the median marker lies below
    the middle of the spread.
    """
    if markers_mm.size == 0 or not np.isfinite(markers_mm).any():
        return None
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        spread = np.nanmedian(np.nanmax(markers_mm, 1) - np.nanmin(markers_mm, 1), axis=0)
        index = int(np.nanargmax(spread))
        column = markers_mm[:, :, index]
        middle = (np.nanmax(column, 1) + np.nanmin(column, 1)) / 2
        below = np.nanmedian(np.nanmedian(column, 1) - middle)
    return _axis_name(index, -below if np.isfinite(below) else 1.0)


def _progression(
    markers_mm: np.ndarray, positions: Mapping[str, np.ndarray], vertical_index: int
) -> str | None:
    """Horizontal axis of the largest pelvis (or marker-centroid) travel, first → last valid frame."""
    pelvis = [positions[n] for n in PELVIS_NAMES if n in positions]
    if pelvis:
        centre = nanmean_quiet(np.stack(pelvis), axis=0)  # (n_frames, 3)
    elif markers_mm.size:
        centre = nanmean_quiet(markers_mm, axis=1)
    else:
        return None
    valid = np.flatnonzero(np.all(np.isfinite(centre), axis=1))
    if valid.size < 2:
        return None
    travel = centre[valid[-1]] - centre[valid[0]]
    travel[vertical_index] = 0.0
    index = int(np.argmax(np.abs(travel)))
    return _axis_name(index, travel[index])


def nanmean_quiet(values: np.ndarray, axis: int) -> np.ndarray:
    """np.nanmean without the all-NaN warning (all-NaN slices give NaN)."""
    count = np.isfinite(values).sum(axis=axis)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.nansum(values, axis=axis) / np.where(count > 0, count, np.nan)
