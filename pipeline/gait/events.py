"""Gait events per foot: foot contact and toe-off, from plates, else marker kinematics, else the file.

Sources, in order of trust (contract `events[].source`):
- "force_plate": the start (foot contact) and end (toe-off) of a plate contact whose landing or
  lift-off is a single foot inside the trial (`Contact.clean_start` / `clean_end`).
- "kinematic": Zeni et al. (2008, Gait Posture 27:710) coordinate method: along the direction of
  progression and relative to the pelvis centre, foot contact is a maximum of the heel's position and
  toe-off a minimum of the toe's position. Each detected time is shifted by a constant calibrated on
  the clean-plate events of the real test files (KINEMATIC_OFFSET_S; docs/processing.md gives the
  measured errors). Used where no plate event of that foot and kind lies within MATCH_S.
- "file": the file's own events, only for a foot and kind the markers could not give (no heel/toe/
  pelvis markers). The readers turn the common label sets into events through ONE table,
  `gaitlab.pipeline.io.event_labels` (Nexus 'Foot Strike'/'Foot Off' with a Left/Right context,
  Visual3D/QTM `LHS RHS LTO RTO`, `Left Heel Strike`, `Initial Contact`, `Toe Off`, `L_FS`, …).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from gaitlab.pipeline.gait.axes import LabAxes
from gaitlab.pipeline.gait.contacts import Contact, FootMarkers
from gaitlab.pipeline.io.trial import FileEvent

MATCH_S = 0.15  # a kinematic event this close to a plate event is the same event
MIN_SEPARATION_S = 0.4  # two foot contacts (or toe-offs) of one foot are at least this apart
PROMINENCE_MM = 100.0  # heel/toe excursion relative to the pelvis (a stride swings ~ 600 mm)
# Zeni-minus-plate bias measured on walk.c3d, PiG_Motion3_FF.c3d, PlugInC3D.c3d, Qualisys.c3d
# (see tests/pipeline/gait/test_events.py::test_kinematic_events_match_plates); subtracted from Zeni.
# Measured 2026-12-13 (9 clean-plate foot contacts, 9 toe-offs): Zeni − plate = −39 ± 25 ms
# (max 65 ms) for foot contact and −5 ± 17 ms (max 35 ms) for toe-off.
KINEMATIC_OFFSET_S = {"foot_contact": -0.039, "toe_off": -0.005}


@dataclass(frozen=True)
class GaitEvent:
    """One event (contract `events[]`)."""

    side: str  # "left" | "right"
    kind: str  # "foot_contact" | "toe_off"
    time_s: float
    source: str  # "force_plate" | "kinematic" | "file"
    plate: int | None = None


def plate_events(contacts: list[Contact]) -> list[GaitEvent]:
    """Foot contacts and toe-offs that the plates show for a single foot inside the trial."""
    events = []
    for contact in contacts:
        if contact.side is None:
            continue
        if contact.clean_start:
            events.append(
                GaitEvent(contact.side, "foot_contact", contact.start_s, "force_plate", contact.plate)
            )
        if contact.clean_end and contact.end_s is not None:
            events.append(GaitEvent(contact.side, "toe_off", contact.end_s, "force_plate", contact.plate))
    return events


def zeni_events(
    feet: FootMarkers, pelvis_mm: np.ndarray | None, time_s: np.ndarray, axes: LabAxes
) -> list[GaitEvent]:
    """Kinematic events by the Zeni coordinate method (module docstring), bias-corrected.

    `feet`: `gaitlab.pipeline.gait.contacts.FootMarkers`; `pelvis_mm`: (n_frames, 3) pelvis centre or None.
    """
    if pelvis_mm is None or time_s.size < 5:
        return []
    rate_hz = 1.0 / float(np.median(np.diff(time_s)))
    events = []
    for side, parts in feet.items():
        for kind, part, sign in (("foot_contact", "heel", 1.0), ("toe_off", "toe", -1.0)):
            if part not in parts:
                continue
            relative = sign * ((parts[part] - pelvis_mm) @ axes.progression_unit)
            for frame in _interior_peaks(relative, rate_hz):
                t = _refine_peak_time(relative, frame, rate_hz) - KINEMATIC_OFFSET_S[kind]
                events.append(GaitEvent(side, kind, float(t), "kinematic"))
    return events


def _interior_peaks(signal: np.ndarray, rate_hz: float) -> list[int]:
    """Frames of prominent local maxima not at a gap or the trial's edge."""
    from scipy.signal import find_peaks  # noqa: PLC0415 — scipy.signal costs 1–2 s; GaitEvent's importers need not pay it

    finite = np.isfinite(signal)
    if finite.sum() < 5:
        return []
    filled = np.interp(np.arange(signal.size), np.flatnonzero(finite), signal[finite])
    peaks, _ = find_peaks(filled, prominence=PROMINENCE_MM, distance=max(int(MIN_SEPARATION_S * rate_hz), 1))
    keep = [p for p in peaks if 0 < p < signal.size - 1 and finite[p - 1 : p + 2].all()]
    return keep


def _refine_peak_time(signal: np.ndarray, frame: int, rate_hz: float) -> float:
    """Sub-frame peak time from a parabola through the frame and its two neighbours."""
    a, b, c = signal[frame - 1], signal[frame], signal[frame + 1]
    denominator = a - 2 * b + c
    shift = 0.5 * (a - c) / denominator if denominator != 0 else 0.0
    return (frame + float(np.clip(shift, -0.5, 0.5))) / rate_hz


def combine_events(
    plate: list[GaitEvent], kinematic: list[GaitEvent], file_events: Iterable[FileEvent]
) -> list[GaitEvent]:
    """Plate events, then kinematic ones no plate event explains, then file events for a foot and
    kind neither gave; sorted by time."""
    chosen = list(plate)
    for event in kinematic:
        if not any(_same(event, other) for other in plate):
            chosen.append(event)
    covered = {(e.side, e.kind) for e in kinematic}
    for file_event in file_events:
        candidate = GaitEvent(file_event.side, file_event.kind, float(file_event.time_s), "file")
        if (candidate.side, candidate.kind) not in covered and not any(
            _same(candidate, other) for other in chosen
        ):
            chosen.append(candidate)
    return sorted(chosen, key=lambda e: (e.time_s, e.side, e.kind))


def _same(a: GaitEvent, b: GaitEvent) -> bool:
    return a.side == b.side and a.kind == b.kind and abs(a.time_s - b.time_s) < MATCH_S


def detect_events(
    contacts: list[Contact],
    feet: FootMarkers,
    pelvis_mm: np.ndarray | None,
    time_s: np.ndarray,
    axes: LabAxes,
    file_events: Iterable[FileEvent] = (),
) -> list[GaitEvent]:
    """All events of the trial (module docstring): the composition of the three sources."""
    return combine_events(plate_events(contacts), zeni_events(feet, pelvis_mm, time_s, axes), file_events)
