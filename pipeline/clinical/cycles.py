"""Full gait cycles per side: foot contact to the next foot contact of the same foot.

A clinical gait cycle (Perry; Vicon Polygon) runs 0–100 % from one foot contact of a foot to its
next one, with that foot's toe-off ("foot off") in between and, for the other foot, its toe-off
(end of the initial double support) and its contact (start of the terminal double support).

Events come from `gaitlab.pipeline.gait.events.detect_events` (plates first, else marker kinematics,
else the file). Near the edges of a trial the Zeni method sees no peak (it needs a frame either
side), so the file's own events (`Trial.events`, e.g. Nexus 'Foot Strike'/'Foot Off') are added
where they lie within `EDGE_S` of the trial's start or end and no detected event of that foot and
kind is within `MATCH_S` (`edge_file_events`).

A cycle is kept when it lasts `MIN_CYCLE_S`–`MAX_CYCLE_S`, lies inside the marker frames and holds
exactly one toe-off of its foot. Its kinetics are usable (`kinetics`) when its stance — foot
contact to toe-off — is one plate contact of that foot that starts and ends with that foot alone
on the plate (`Contact.clean_start` and `clean_end`, thesis §6.3.6's clean contact).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from itertools import pairwise

from gaitlab.pipeline.gait.contacts import Contact
from gaitlab.pipeline.gait.events import MATCH_S, GaitEvent
from gaitlab.pipeline.io.trial import FileEvent

SIDES = ("left", "right")
MIN_CYCLE_S = 0.5
MAX_CYCLE_S = 2.5
EDGE_S = 0.25  # file events this close to a trial end are used where detection is blind
PLATE_MATCH_S = 0.02  # a plate contact's start/end this close to the cycle's events is its stance


@dataclass(frozen=True)
class GaitCycle:
    """One full gait cycle of `side` (times in s from the trial's first frame)."""

    side: str
    start_s: float  # foot contact (0 %)
    end_s: float  # next foot contact of the same foot (100 %)
    foot_off_s: float  # this foot's toe-off
    opposite_foot_off_s: float | None  # the other foot's toe-off after start_s
    opposite_foot_contact_s: float | None  # the other foot's contact after that
    sources: tuple[str, ...]  # source of start, foot off, end
    kinetics: bool  # a clean plate contact carries the whole stance
    kinetics_note: str  # why not ('' when kinetics)
    plate: int | None = None

    @property
    def duration_s(self) -> float:
        return self.end_s - self.start_s

    def percent(self, time_s: float | None) -> float | None:
        """`time_s` as % of this cycle."""
        return None if time_s is None else 100.0 * (time_s - self.start_s) / self.duration_s


def other_side(side: str) -> str:
    return "right" if side == "left" else "left"


def edge_file_events(
    detected: list[GaitEvent], file_events: Iterable[FileEvent], last_s: float
) -> list[GaitEvent]:
    """The file's events near the trial's ends that detection could not see (module docstring)."""
    extra = []
    for event in file_events:
        time_s = float(event.time_s)
        near_edge = time_s <= EDGE_S or time_s >= last_s - EDGE_S
        inside = 0.0 <= time_s <= last_s
        seen = any(
            d.side == event.side and d.kind == event.kind and abs(d.time_s - time_s) < MATCH_S
            for d in detected
        )
        if near_edge and inside and not seen:
            extra.append(GaitEvent(event.side, event.kind, time_s, "file"))
    return sorted(detected + extra, key=lambda e: (e.time_s, e.side, e.kind))


def gait_cycles(events: list[GaitEvent], contacts: list[Contact], last_s: float) -> list[GaitCycle]:
    """Every valid full cycle of both feet, in time order (module docstring)."""
    cycles = []
    for side in SIDES:
        strikes = [e for e in events if e.side == side and e.kind == "foot_contact"]
        for first, second in pairwise(strikes):
            cycle = _cycle(side, first, second, events, contacts, last_s)
            if cycle is not None:
                cycles.append(cycle)
    return sorted(cycles, key=lambda c: (c.start_s, c.side))


def _cycle(
    side: str,
    first: GaitEvent,
    second: GaitEvent,
    events: list[GaitEvent],
    contacts: list[Contact],
    last_s: float,
) -> GaitCycle | None:
    duration = second.time_s - first.time_s
    if not MIN_CYCLE_S <= duration <= MAX_CYCLE_S or first.time_s < 0 or second.time_s > last_s:
        return None
    between = [e for e in events if first.time_s < e.time_s < second.time_s]
    offs = [e for e in between if e.side == side and e.kind == "toe_off"]
    if len(offs) != 1:
        return None
    other = other_side(side)
    opposite_off = next((e.time_s for e in between if e.side == other and e.kind == "toe_off"), None)
    opposite_on = next(
        (
            e.time_s
            for e in between
            if e.side == other
            and e.kind == "foot_contact"
            and (opposite_off is None or e.time_s > opposite_off)
        ),
        None,
    )
    plate, note = _stance_plate(side, first.time_s, offs[0].time_s, contacts)
    return GaitCycle(
        side,
        first.time_s,
        second.time_s,
        offs[0].time_s,
        opposite_off,
        opposite_on,
        (first.source, offs[0].source, second.source),
        plate is not None,
        note,
        plate,
    )


def _stance_plate(
    side: str, contact_s: float, off_s: float, contacts: list[Contact]
) -> tuple[int | None, str]:
    """The plate whose clean contact of `side` is this stance, else None and why."""
    for contact in contacts:
        if contact.side != side or abs(contact.start_s - contact_s) > PLATE_MATCH_S:
            continue
        if contact.end_s is None or abs(contact.end_s - off_s) > PLATE_MATCH_S:
            return None, f"the stance on force plate {contact.plate} does not end on it"
        if not (contact.clean_start and contact.clean_end):
            return None, f"force plate {contact.plate} is not clean: {contact.reason}"
        return contact.plate, ""
    return None, "no force plate under this stance"
