"""Foot contacts on force plates: when, which foot, and whether the contact is clean.

Thesis §6.3.6: "A clean contact was defined as one where the landing foot contacted exclusively one
force plate"; the analysed half cycle needs clean contacts (§6.3.7). Here:

1. Load intervals per plate from the baseline-corrected vertical GRF with hysteresis: a contact
   switches on when the force exceeds ON_N and off when it falls below OFF_N; intervals shorter than
   MIN_DURATION_S are dropped. `start_s` is the first sample above OFF_N of the interval (the force
   is already rising through the on-threshold), `end_s` the last sample above OFF_N, or None when
   the trial ends loaded.
2. The foot: the side whose heel→toe line (horizontal) lies nearest the COP over the contact.
3. Clean: the contact starts and ends inside the trial, and no other foot is on the plate: with
   plate corners (C3D), none of the other foot's heel/toe/met markers is inside the plate outline
   while low and still for OTHER_FOOT_MIN_S; without corners (CSV), the COP never strays more than
   COP_STRAY_MM from the assigned foot for that long (a second foot drags the COP towards it).

Foot markers come as `FootMarkers`: per side, named (n_frames, 3) lab arrays (NaN gaps).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gaitlab.pipeline.gait.axes import LabAxes
from gaitlab.pipeline.gait.force_plates import PlateForces
from gaitlab.pipeline.kinematics.markers import MarkerSet, forefoot_names

ON_N = 20.0
OFF_N = 10.0
MIN_DURATION_S = 0.05
OTHER_FOOT_MIN_S = 0.03
LOW_MARGIN_MM = 40.0  # a marker is "low" within this height of its own lowest position
STILL_MM_S = 600.0  # a marker is "still" below this horizontal speed
COP_STRAY_MM = 80.0
FOOT_PARTS = ("heel", "toe", "met", "ankle")

FootMarkers = dict[
    str, dict[str, np.ndarray]
]  # {"left"|"right": {"heel"|"toe"|"met"|"ankle": (n_frames, 3) lab mm}}


@dataclass(frozen=True)
class Contact:
    """One foot contact on one plate (contract `contacts[]`, plus diagnostics)."""

    plate: int  # 1-based plate index as in the file
    side: str | None  # "left" | "right"; None when no foot markers tell
    start_s: float
    end_s: float | None  # None when the trial ends with the plate loaded
    clean: bool
    start_index: int  # analog sample of start_s
    end_index: int  # last loaded analog sample (inclusive)
    reason: str  # why it is not clean ('' when clean)
    clean_start: bool = False  # its start is a single-foot landing inside the trial
    clean_end: bool = False  # its end is a single-foot lift-off inside the trial
    shared_from_s: float | None = None  # another foot is on the plate from this time on


def foot_markers_from(markers: MarkerSet) -> FootMarkers:
    """Heel/toe/met/ankle per side from a `MarkerSet` (met = MT1; toe = `markers.forefoot_names`)."""
    positions = getattr(markers, "positions_mm", {}) or {}
    feet: FootMarkers = {}
    for side, prefix in (("left", "L"), ("right", "R")):
        toe = forefoot_names(markers, prefix)[0] if positions else None
        names = {"heel": prefix + "HEE", "toe": toe, "met": prefix + "MT1", "ankle": prefix + "ANK"}
        parts = {part: positions[name] for part, name in names.items() if name in positions}
        if parts:
            feet[side] = parts
    return feet


def load_intervals(vertical_N: np.ndarray, rate_hz: float) -> list[tuple[int, int]]:
    """[(first, last)] inclusive sample ranges of hysteresis load intervals (module docstring, 1)."""
    above_off = vertical_N > OFF_N
    edges = np.diff(np.concatenate([[False], above_off, [False]]).astype(np.int8))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
    min_samples = MIN_DURATION_S * rate_hz
    return [
        (int(a), int(b))
        for a, b in zip(starts, stops, strict=True)
        if (vertical_N[a : b + 1] > ON_N).any() and b - a + 1 >= min_samples
    ]


def detect_contacts(
    plates: tuple[PlateForces, ...], feet: FootMarkers, marker_rate_hz: float, axes: LabAxes
) -> list[Contact]:
    """All contacts on all plates, in time order (see module docstring)."""
    contacts = []
    for plate in plates:
        for first, last in load_intervals(plate.vertical_N, plate.rate_hz):
            contacts.append(_classify(plate, first, last, feet, marker_rate_hz, axes))
    return sorted(contacts, key=lambda c: (c.start_s, c.plate))


def _classify(
    plate: PlateForces, first: int, last: int, feet: FootMarkers, marker_rate_hz: float, axes: LabAxes
) -> Contact:
    n = plate.vertical_N.shape[0]
    frames = _frames_between(first / plate.rate_hz, last / plate.rate_hz, marker_rate_hz, feet)
    cop = _cop_at_frames(plate, frames, marker_rate_hz)
    distance = {side: _distance_to_foot(cop, parts, frames, axes) for side, parts in feet.items()}
    medians = {side: np.nanmedian(d) for side, d in distance.items() if np.isfinite(d).any()}
    side = min(medians, key=lambda s: medians[s]) if medians else None
    reasons, shared_s = [], None
    if first == 0:
        reasons.append("the plate is loaded from the first sample")
    if last == n - 1:
        reasons.append("the trial ends with the plate loaded")
    if side is None:
        reasons.append("no foot markers to tell which foot")
    else:
        shared_s = _other_foot_span(plate, side, frames, feet, distance[side], marker_rate_hz, axes)
        if shared_s is not None:
            reasons.append(shared_s[2])
    start_s, end_s = first / plate.rate_hz, last / plate.rate_hz
    single_start = side is not None and (shared_s is None or shared_s[0] > start_s + 0.05)
    single_end = side is not None and (shared_s is None or shared_s[1] < end_s - 0.05)
    return Contact(
        plate=plate.index,
        side=side,
        start_s=start_s,
        end_s=None if last == n - 1 else end_s,
        clean=not reasons,
        start_index=first,
        end_index=last,
        reason="; ".join(reasons),
        clean_start=first > 0 and single_start,
        clean_end=last < n - 1 and single_end,
        shared_from_s=None if shared_s is None else shared_s[0],
    )


def _frames_between(start_s: float, end_s: float, rate_hz: float, feet: FootMarkers) -> np.ndarray:
    n_frames = min((len(p) for parts in feet.values() for p in parts.values()), default=0)
    first = int(np.ceil(start_s * rate_hz - 1e-9))
    last = int(np.floor(end_s * rate_hz + 1e-9))
    return np.arange(max(first, 0), min(last, n_frames - 1) + 1)


def _cop_at_frames(plate: PlateForces, frames: np.ndarray, marker_rate_hz: float) -> np.ndarray:
    index = np.clip(
        np.round(frames / marker_rate_hz * plate.rate_hz).astype(int), 0, plate.cop_mm.shape[0] - 1
    )
    return plate.cop_mm[index]


def _horizontal(points: np.ndarray, axes: LabAxes) -> np.ndarray:
    up = axes.vertical_unit
    return points - (points @ up)[..., None] * up


def _distance_to_foot(
    cop: np.ndarray, parts: dict[str, np.ndarray], frames: np.ndarray, axes: LabAxes
) -> np.ndarray:
    """(n_frames_in_contact,) horizontal distance of the COP to the heel→toe segment (mm);
    without a heel marker, the ankle→toe segment."""
    rear = parts.get("heel", parts.get("ankle"))
    if rear is None or "toe" not in parts or frames.size == 0:
        return np.full(frames.size, np.nan)
    heel = _horizontal(rear[frames], axes)
    toe = _horizontal(parts["toe"][frames], axes)
    point = _horizontal(np.nan_to_num(cop, nan=np.nan), axes)
    along = toe - heel
    with np.errstate(invalid="ignore", divide="ignore"):
        u = np.clip(
            np.einsum("ij,ij->i", point - heel, along) / np.einsum("ij,ij->i", along, along), 0.0, 1.0
        )
    return np.linalg.norm(point - (heel + u[:, None] * along), axis=1)


def _other_foot_span(
    plate: PlateForces,
    side: str,
    frames: np.ndarray,
    feet: FootMarkers,
    own_distance: np.ndarray,
    marker_rate_hz: float,
    axes: LabAxes,
) -> tuple[float, float, str] | None:
    """(first_s, last_s, reason) while another foot shares this plate, or None when none does."""
    min_frames = max(int(np.ceil(OTHER_FOOT_MIN_S * marker_rate_hz)), 2)
    other = "right" if side == "left" else "left"
    if plate.corners_mm is not None and other in feet:
        shared = _markers_on_plate(plate.corners_mm, feet[other], frames, axes, marker_rate_hz)
        what = f"the {other} foot is also on the plate"
    else:
        shared = own_distance > COP_STRAY_MM
        what = (
            f"the COP leaves the {side} foot by more than {COP_STRAY_MM:.0f} mm (a second foot on the plate?)"
        )
    if _longest_run(shared) < min_frames:
        return None
    hits = frames[np.flatnonzero(shared)] / marker_rate_hz
    return float(hits[0]), float(hits[-1]), f"{what} from {hits[0]:.2f} s"


def _markers_on_plate(
    corners_mm: np.ndarray, parts: dict[str, np.ndarray], frames: np.ndarray, axes: LabAxes, rate_hz: float
) -> np.ndarray:
    """(n_frames_in_contact,) bool: some heel/toe/met marker of this foot inside the plate's
    (4, 3) corners, low and still."""
    on = np.zeros(frames.size, dtype=bool)
    up = axes.vertical_unit
    for name in ("heel", "toe", "met"):
        if name not in parts or frames.size == 0:
            continue
        track = parts[name]
        height = track @ up
        if not np.isfinite(height).any():
            continue
        low = height[frames] < np.nanmin(height) + LOW_MARGIN_MM
        speed = _horizontal_speed(track, axes, rate_hz)[frames]
        still = speed < STILL_MM_S
        inside = _inside_polygon(_horizontal(track[frames], axes), _horizontal(corners_mm, axes))
        on |= low & still & inside
    return on


def _horizontal_speed(track: np.ndarray, axes: LabAxes, rate_hz: float) -> np.ndarray:
    """(n_frames,) horizontal speed (mm/s) of a (n_frames, 3) track, central differences."""
    if track.shape[0] < 2:
        return np.zeros(track.shape[0])
    flat = _horizontal(track, axes)
    return np.linalg.norm(np.gradient(flat, axis=0), axis=1) * rate_hz


def _inside_polygon(points: np.ndarray, corners: np.ndarray) -> np.ndarray:
    """(n,) bool: horizontal points inside the convex polygon of the (4, 3) corners (NaN → False)."""
    centre = corners.mean(axis=0)
    inside = np.isfinite(points).all(axis=1)
    normal = np.cross(corners[1] - corners[0], corners[2] - corners[1])
    for k in range(len(corners)):
        a, b = corners[k], corners[(k + 1) % len(corners)]
        side_ref = np.cross(b - a, centre - a) @ normal
        side = np.cross(b - a, np.nan_to_num(points) - a) @ normal
        inside &= side * side_ref >= 0
    return inside


def _longest_run(flags: np.ndarray) -> int:
    best = run = 0
    for flag in flags:
        run = run + 1 if flag else 0
        best = max(best, run)
    return best
