"""`GaitAnalysis`: what the plates and foot markers say about the steps of one trial.

`gaitlab.pipeline.process.analyse_gait` builds it from the gait steps (axes, plates, contacts,
events, half cycle); the clinical curves and the exports read it.
"""

from __future__ import annotations

from dataclasses import dataclass

from gaitlab.pipeline.gait.axes import LabAxes
from gaitlab.pipeline.gait.contacts import Contact
from gaitlab.pipeline.gait.events import GaitEvent
from gaitlab.pipeline.gait.force_plates import PlateForces
from gaitlab.pipeline.gait.half_cycle import HalfCycleResult


@dataclass(frozen=True)
class GaitAnalysis:
    """Everything the plates and foot markers say about the steps of one trial."""

    axes: LabAxes
    plates: tuple[PlateForces, ...]
    contacts: list[Contact]
    events: list[GaitEvent]
    half_cycle: HalfCycleResult
    floor_mm: float | None  # plate surface along up; None without plates
    pelvis_travel_mm: float | None = None  # pelvis centre, first → last seen frame, along progression
