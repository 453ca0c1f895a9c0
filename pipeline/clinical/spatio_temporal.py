"""The spatio-temporal table of one gait cycle (Vicon Polygon's "temporal-spatial parameters").

Per cycle of a foot (times from `GaitCycle`, positions from that foot's and the other foot's heel
markers along the walking direction):

    cadence_steps_min          120 / stride time (two steps per stride)
    stride_time_s              foot contact → next contact of the same foot
    step_time_s                the other foot's last contact before this one → this contact
    speed_m_s                  stride length / stride time
    stride_length_m            heel travel between the two contacts
    step_length_m              this heel ahead of the other heel at this foot's contact
    stance_percent             foot off, % of the cycle
    swing_percent              100 − stance
    opposite_foot_off_percent  end of the first double support
    opposite_foot_contact_percent  start of the second double support
    single_support_percent     opposite foot off → opposite foot contact
    double_support_percent     both double supports: (opposite foot off) + (foot off − opposite contact)
"""

from __future__ import annotations

import numpy as np

from gaitlab.pipeline.clinical.cycles import GaitCycle, other_side
from gaitlab.pipeline.gait.events import GaitEvent

SPATIO_TEMPORAL = (
    "cadence_steps_min",
    "speed_m_s",
    "stride_time_s",
    "step_time_s",
    "stride_length_m",
    "step_length_m",
    "stance_percent",
    "swing_percent",
    "opposite_foot_off_percent",
    "opposite_foot_contact_percent",
    "single_support_percent",
    "double_support_percent",
)


def heel_along_at(heel_along_mm: np.ndarray, time_s: np.ndarray, at_s: float) -> float | None:
    """The heel's progression coordinate (mm) at `at_s`, linear between the nearest seen frames."""
    seen = np.isfinite(heel_along_mm)
    if seen.sum() < 2 or not time_s[seen][0] <= at_s <= time_s[seen][-1]:
        return None
    return float(np.interp(at_s, time_s[seen], heel_along_mm[seen]))


def cycle_spatio_temporal(
    cycle: GaitCycle, heel_along_mm: dict[str, np.ndarray], time_s: np.ndarray, events: list[GaitEvent]
) -> dict[str, float | None]:
    """{SPATIO_TEMPORAL: value or None} of one cycle (module docstring); `heel_along_mm`: per side
    (n_frames,) heel position along the progression; `events`: the trial's GaitEvents."""
    other = other_side(cycle.side)
    start_mm = heel_along_at(heel_along_mm[cycle.side], time_s, cycle.start_s)
    end_mm = heel_along_at(heel_along_mm[cycle.side], time_s, cycle.end_s)
    other_mm = heel_along_at(heel_along_mm[other], time_s, cycle.start_s)
    stride_m = None if start_mm is None or end_mm is None else (end_mm - start_mm) / 1000.0
    step_m = None if start_mm is None or other_mm is None else (start_mm - other_mm) / 1000.0
    before = [
        e.time_s
        for e in events
        if e.side == other
        and e.kind == "foot_contact"
        and cycle.start_s - 0.5 * cycle.duration_s - 0.3 < e.time_s < cycle.start_s
    ]
    off, on = cycle.percent(cycle.opposite_foot_off_s), cycle.percent(cycle.opposite_foot_contact_s)
    stance = 100.0 * (cycle.foot_off_s - cycle.start_s) / cycle.duration_s
    return {
        "cadence_steps_min": 120.0 / cycle.duration_s,
        "speed_m_s": None if stride_m is None else stride_m / cycle.duration_s,
        "stride_time_s": cycle.duration_s,
        "step_time_s": cycle.start_s - before[-1] if before else None,
        "stride_length_m": stride_m,
        "step_length_m": step_m,
        "stance_percent": stance,
        "swing_percent": 100.0 - stance,
        "opposite_foot_off_percent": off,
        "opposite_foot_contact_percent": on,
        "single_support_percent": None if off is None or on is None else on - off,
        "double_support_percent": None if off is None or on is None else off + (stance - on),
    }
