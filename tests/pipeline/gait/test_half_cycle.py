"""The thesis's half cycle: lead contact → trail toe-off → trail contact, preferring plate events."""

from __future__ import annotations

import pytest

from gaitlab.pipeline.gait.events import GaitEvent
from gaitlab.pipeline.gait.half_cycle import find_half_cycle


def ev(side, kind, t, source="force_plate"):
    return GaitEvent(side, {"fc": "foot_contact", "to": "toe_off"}[kind], t, source)


WALK = [
    ev("right", "fc", 0.10),
    ev("left", "to", 0.22),
    ev("left", "fc", 0.60),
    ev("right", "to", 0.72),
    ev("right", "fc", 1.10),
    ev("left", "to", 1.22),
]


def test_the_first_complete_plate_window_is_found():
    result = find_half_cycle(WALK)
    assert result.error is None
    cycle = result.cycle
    assert (cycle.lead_side, cycle.start_s, cycle.toe_off_s, cycle.end_s) == ("right", 0.10, 0.22, 0.60)
    assert cycle.trail_side == "left" and cycle.n_plate_events == 3


def test_a_window_on_plates_beats_an_earlier_kinematic_one():
    events = [ev("right", "fc", 0.10, "kinematic"), *WALK[1:]]
    cycle = find_half_cycle(events).cycle
    assert (cycle.lead_side, cycle.start_s) == ("left", 0.60)
    assert cycle.sources == ("force_plate", "force_plate", "force_plate")


def test_kinematic_events_still_make_a_window_when_nothing_better_exists():
    events = [GaitEvent(e.side, e.kind, e.time_s, "kinematic") for e in WALK[:3]]
    cycle = find_half_cycle(events).cycle
    assert cycle.start_s == 0.10 and cycle.n_plate_events == 0


def test_a_lead_toe_off_inside_the_window_breaks_it():
    events = [
        ev("right", "fc", 0.10),
        ev("left", "to", 0.22),
        ev("right", "to", 0.40),
        ev("left", "fc", 0.60),
    ]
    result = find_half_cycle(events)
    assert result.cycle is None and "no half cycle" in result.error


def test_a_gap_of_missing_events_longer_than_a_step_is_not_a_half_cycle():
    events = [ev("right", "fc", 0.10), ev("left", "to", 0.22), ev("left", "fc", 2.00)]
    assert find_half_cycle(events).cycle is None


@pytest.mark.parametrize(
    "events, words", [([], "no gait events"), ([ev("left", "fc", 0.5)], "left foot_contact")]
)
def test_no_window_says_why(events, words):
    result = find_half_cycle(events)
    assert result.cycle is None and words in result.error


def test_among_equal_windows_the_one_with_double_support_on_plates_wins():
    """Qualisys.c3d's case: the trail foot's earlier stance is off the plates."""
    events = [
        ev("left", "fc", 0.07),
        ev("right", "to", 0.18, "kinematic"),
        ev("right", "fc", 0.54),
        ev("left", "to", 0.63),
        ev("left", "fc", 1.02, "kinematic"),
    ]
    cycle = find_half_cycle(events).cycle
    assert (cycle.lead_side, cycle.start_s, cycle.end_s) == ("right", 0.54, 1.02)
    assert cycle.plate_double_support
