"""The thesis's half gait cycle: the analysed window of a walking trial.

Thesis §6.3.7: the data run "from the first time frame where a force value was registered on force
plate 2 ... until the final time frame before a force value was recorded on force plate 3", i.e.
from the lead foot's contact (start of double support), through the trailing foot's toe-off (end of
double support, start of single support), to the trailing foot's next contact. With events instead
of plate numbers: lead FC at t0, then the first trail TO after t0, then the first trail FC after it,
with no lead toe-off in between (the lead foot is the stance foot throughout).

Among all such windows the one with the most force-plate events wins, so a window on plates is
preferred to a kinematic one; among equals, one whose double support (lead contact and trail
toe-off) is on plates — then both feet's GRF is known throughout — then the earliest. No window → `HalfCycle` None with the reason.
"""

from __future__ import annotations

from dataclasses import dataclass

from gaitlab.pipeline.gait.events import GaitEvent

MAX_HALF_CYCLE_S = 1.5  # a half cycle longer than this is not one step (missed events)


@dataclass(frozen=True)
class HalfCycle:
    """Contract `cycle`: lead side and the three event times (s), plus where each came from."""

    lead_side: str
    start_s: float  # lead foot contact
    toe_off_s: float  # trail toe-off
    end_s: float  # trail foot contact
    sources: tuple[str, str, str]

    @property
    def trail_side(self) -> str:
        return "right" if self.lead_side == "left" else "left"

    @property
    def plate_double_support(self) -> bool:
        """Both double-support events on plates: the GRF of both feet is known in the window."""
        return self.sources[0] == self.sources[1] == "force_plate"

    @property
    def n_plate_events(self) -> int:
        return sum(source == "force_plate" for source in self.sources)


@dataclass(frozen=True)
class HalfCycleResult:
    cycle: HalfCycle | None
    error: str | None  # why there is no window (None when there is one)


def find_half_cycle(events: list[GaitEvent]) -> HalfCycleResult:
    """The best half-cycle window among `events` (module docstring)."""
    candidates = [
        c for c in (_window_from(e, events) for e in events if e.kind == "foot_contact") if c is not None
    ]
    if not candidates:
        return HalfCycleResult(None, _no_window_reason(events))
    best = max(candidates, key=lambda c: (c.n_plate_events, c.plate_double_support, -c.start_s))
    return HalfCycleResult(best, None)


def _window_from(lead_fc: GaitEvent, events: list[GaitEvent]) -> HalfCycle | None:
    lead, trail = lead_fc.side, "right" if lead_fc.side == "left" else "left"
    later = sorted((e for e in events if e.time_s > lead_fc.time_s), key=lambda e: e.time_s)
    toe_off = next((e for e in later if e.side == trail and e.kind == "toe_off"), None)
    if toe_off is None:
        return None
    contact = next(
        (e for e in later if e.side == trail and e.kind == "foot_contact" and e.time_s > toe_off.time_s), None
    )
    if contact is None or contact.time_s - lead_fc.time_s > MAX_HALF_CYCLE_S:
        return None
    if any(
        e.side == trail and e.kind == "foot_contact" and lead_fc.time_s < e.time_s < toe_off.time_s
        for e in events
    ):
        return None
    if any(e.side == lead and lead_fc.time_s < e.time_s <= contact.time_s for e in events):
        return None  # the lead foot left the ground (or landed again) inside the window
    return HalfCycle(
        lead, lead_fc.time_s, toe_off.time_s, contact.time_s, (lead_fc.source, toe_off.source, contact.source)
    )


def _no_window_reason(events: list[GaitEvent]) -> str:
    if not events:
        return (
            "no gait events: no clean force-plate contact, and the heel/toe and pelvis markers "
            "did not show a step; check the marker labels (--markers) or the trial"
        )
    kinds = sorted({f"{e.side} {e.kind}" for e in events})
    return (
        "no half cycle (lead foot contact → trail toe-off → trail foot contact) among the "
        f"events found ({', '.join(kinds)}); the trial may be too short to hold one step"
    )
