"""The trial document's `clinical` block: every full gait cycle per side, and their mean ± SD.

    clinical_block(trial, markers, gait, joints, mass_kg, height_mm) -> ClinicalDoc | None
    summarise(cycles, ...) -> ClinicalDoc          mean ± SD per side over the given cycles
    pool_clinical(documents) -> ClinicalDoc        the cycles of several trials (a visit) pooled

Cycles: `gaitlab.pipeline.clinical.cycles` (foot contact → foot contact, per foot). Angles:
`gaitlab.pipeline.clinical.angles` (pelvis-relative hip, knee, ankle, pelvis tilt) from gaitlab's
own joint centres. Moments and powers: `gaitlab.pipeline.clinical.kinetics`, only for cycles with a
clean plate under the stance. Each cycle is resampled at 0, 1, …, 100 % (not-a-knot cubic through
the whole trial's frames, so 0 % and 100 % fall on the foot contacts; gaps stay gaps). Means and
sample SDs (n − 1) are over the cycles that have a value at that point; `n_cycles` counts the
cycles that have the channel at all. The thesis's half-cycle channels (`sagittal`, `normalised`)
are not touched: the fits use them.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import numpy as np

from gaitlab.pipeline.clinical.angles import ANGLE_CHANNELS, clinical_angles_deg
from gaitlab.pipeline.clinical.cycles import (
    SIDES,
    GaitCycle,
    edge_file_events,
    gait_cycles,
)
from gaitlab.pipeline.clinical.kinetics import (
    LegInputs,
    leg_kinetics,
)
from gaitlab.pipeline.clinical.spatio_temporal import (
    SPATIO_TEMPORAL,
    cycle_spatio_temporal,
)
from gaitlab.pipeline.documents.clinical import (
    CHANNELS,
    ClinicalCycleDoc,
    ClinicalDoc,
    ClinicalSideDoc,
    CurveDoc,
    StatDoc,
)
from gaitlab.pipeline.documents.trial import TrialDocument, numbers_json
from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.gait.analysis import GaitAnalysis
from gaitlab.pipeline.gait.axes import LabAxes
from gaitlab.pipeline.gait.events import GaitEvent
from gaitlab.pipeline.io.trial import Trial
from gaitlab.pipeline.kinematics.joint_centres import JointCentres
from gaitlab.pipeline.kinematics.markers import MarkerSet
from gaitlab.pipeline.kinematics.normalise import resample
from gaitlab.pipeline.kinematics.pelvis import pelvis_frame

PERCENT = np.arange(101, dtype=float)
TRUNK_NOTE = (
    "no trunk curve: gaitlab reads no trunk markers, so a trunk (HAT) angle would be the "
    "thesis's assumption (upright), not a measurement"
)


def clinical_block(
    trial: Trial,
    markers: MarkerSet,
    gait: GaitAnalysis,
    joints: JointCentres,
    *,
    mass_kg: float | None,
    height_mm: float | None,
    floor_mm: float,
) -> ClinicalDoc:
    """The `clinical` block of one processed trial (module docstring). `gait`: the
    `process.GaitAnalysis`; `joints`: the lab `JointCentres`; `floor_mm`: floor along the vertical."""
    time_s = trial.time_s
    events, cycles = trial_cycles(trial, gait)
    angles = trial_angles_deg(markers, joints, gait.axes)
    heel_along = {side: joints.by_side[side]["heel"] @ gait.axes.progression_unit for side in SIDES}
    kinetics_ok = bool(mass_kg and height_mm)
    kinetics: dict[int, dict[str, np.ndarray]] = {}  # id(cycle) → its kinetic channels
    for side in SIDES if kinetics_ok else ():
        mine = [c for c in cycles if c.side == side and c.kinetics]
        if mine:
            leg = leg_inputs(trial, side, joints, angles, gait, floor_mm, mass_kg, height_mm)
            kinetics.update(zip(map(id, mine), leg_kinetics(leg, mine, [PERCENT] * len(mine)), strict=True))
    docs = []
    for cycle in cycles:
        curves = {
            name: resample(
                time_s, angles[cycle.side][name], cycle.start_s + PERCENT / 100.0 * cycle.duration_s
            )
            for name in ANGLE_CHANNELS
        }
        curves.update(kinetics.get(id(cycle), {}))
        docs.append(
            _cycle_doc(cycle, curves, cycle_spatio_temporal(cycle, heel_along, time_s, events), kinetics_ok)
        )
    return summarise(
        docs,
        mass_kg=float(mass_kg) if kinetics_ok and mass_kg else None,
        warnings=_warnings(cycles, events, kinetics_ok),
    )


def trial_cycles(trial: Trial, gait: GaitAnalysis) -> tuple[list[GaitEvent], list[GaitCycle]]:
    """(events with the file's edge events, the full cycles of both feet) of one trial."""
    last_s = float(trial.time_s[-1])
    events = edge_file_events(list(gait.events), trial.events, last_s)
    return events, gait_cycles(events, gait.contacts, last_s)


def trial_angles_deg(
    markers: MarkerSet, joints: JointCentres, axes: LabAxes
) -> dict[str, dict[str, np.ndarray]]:
    """{side: {ANGLE_CHANNELS: (n_frames,)}} over the whole trial."""
    frame = pelvis_frame(markers)
    return {
        side: clinical_angles_deg(
            frame.rotation, joints.by_side[side], axes.vertical_unit, axes.progression_unit, side
        )
        for side in SIDES
    }


def leg_inputs(
    trial: Trial,
    side: str,
    joints: JointCentres,
    angles: dict[str, dict[str, np.ndarray]],
    gait: GaitAnalysis,
    floor_mm: float,
    mass_kg: float | None,
    height_mm: float | None,
) -> LegInputs:
    """One leg's `LegInputs` for `leg_cycle_kinetics` (the callers give kinetics only a subject with
    a mass and a height)."""
    if mass_kg is None or height_mm is None:
        raise ValueError("leg kinetics need the subject's mass and height")
    points = {name: joints.by_side[side][name] for name in ("met", "ankle", "knee", "hip")}
    return LegInputs(
        side,
        trial.time_s,
        trial.marker_rate_hz,
        points,
        angles[side]["pelvis_tilt_deg"],
        gait.axes,
        floor_mm,
        gait.contacts,
        gait.plates,
        float(height_mm) / 1000.0,
        float(mass_kg),
    )


def _cycle_doc(
    cycle: GaitCycle, curves: dict[str, np.ndarray], table: dict[str, float | None], kinetics_ok: bool
) -> ClinicalCycleDoc:
    note = (
        cycle.kinetics_note
        if kinetics_ok or not cycle.kinetics
        else "no subject height or mass: no moments or powers"
    )
    return ClinicalCycleDoc(
        side=cycle.side,
        start_s=cycle.start_s,
        end_s=cycle.end_s,
        foot_off_s=cycle.foot_off_s,
        opposite_foot_off_s=cycle.opposite_foot_off_s,
        opposite_foot_contact_s=cycle.opposite_foot_contact_s,
        sources=list(cycle.sources),
        kinetics=cycle.kinetics and kinetics_ok,
        kinetics_note=note,
        plate=cycle.plate,
        curves={name: numbers_json(values) for name, values in curves.items()},
        spatio_temporal=table,
    )


def _warnings(cycles: list[GaitCycle], events: list[GaitEvent], kinetics_ok: bool) -> list[str]:
    out = []
    for side in SIDES:
        mine = [c for c in cycles if c.side == side]
        if not mine:
            out.append(
                f"no full {side} gait cycle in this trial (two {side} foot contacts with a "
                "toe-off between are needed): no {side} curves".replace("{side}", side)
            )
        elif kinetics_ok and not any(c.kinetics for c in mine):
            out.append(f"no {side} cycle has a clean force-plate contact: no {side} moments or powers")
    if any("kinematic" in c.sources or "file" in c.sources for c in cycles):
        out.append(
            "some cycle events come from marker kinematics or the file, not force plates (timing ~ ±25 ms)"
        )
    if not kinetics_ok:
        out.append("no subject height or mass: no moments or powers")
    return out


def summarise(
    cycles: list[ClinicalCycleDoc], *, mass_kg: float | None, warnings: list[str], n_trials: int = 1
) -> ClinicalDoc:
    """The `ClinicalDoc` of these cycles: per side, the mean ± SD curves and table."""
    sides = {}
    for side in SIDES:
        mine = [c for c in cycles if c.side == side]
        curves = {
            name: _curve([c.curves[name] for c in mine if name in c.curves])
            for name in CHANNELS
            if any(name in c.curves for c in mine)
        }
        table = {name: _stat([c.spatio_temporal.get(name) for c in mine]) for name in SPATIO_TEMPORAL}
        sides[side] = ClinicalSideDoc(
            n_cycles=len(mine),
            n_kinetic_cycles=sum(c.kinetics for c in mine),
            curves=curves,
            spatio_temporal=table,
        )
    return ClinicalDoc(
        percent=PERCENT.tolist(),
        channels=dict(CHANNELS),
        cycles=cycles,
        sides=sides,
        trunk=TRUNK_NOTE,
        mass_kg=mass_kg,
        warnings=list(dict.fromkeys(warnings)),
        n_trials=n_trials,
    )


def _curve(values: list[list[float | None]]) -> CurveDoc:
    stack = np.array([[np.nan if v is None else v for v in row] for row in values], dtype=float)
    counts = np.isfinite(stack).sum(axis=0)
    mean = np.nansum(stack, axis=0) / np.maximum(counts, 1)
    mean[counts == 0] = np.nan
    sd = None
    if len(values) > 1:
        squares = np.nansum((stack - mean) ** 2, axis=0)
        sd = np.sqrt(squares / np.maximum(counts - 1, 1))
        sd[counts < 2] = np.nan
    return CurveDoc(
        mean=numbers_json(mean), sd=None if sd is None else numbers_json(sd), n_cycles=len(values)
    )


def _stat(values: list[float | None]) -> StatDoc:
    finite = np.array([v for v in values if v is not None and np.isfinite(v)], dtype=float)
    return StatDoc(
        mean=float(finite.mean()) if finite.size else None,
        sd=float(finite.std(ddof=1)) if finite.size > 1 else None,
        n=int(finite.size),
    )


def pool_clinical(documents: Iterable[TrialDocument | dict[str, Any] | ClinicalDoc]) -> ClinicalDoc:
    """One `ClinicalDoc` from the cycles of several trials (e.g. a visit's): `documents` are
    `TrialDocument`s, their JSON dicts, or `ClinicalDoc`s. Each pooled cycle's `trial` is its
    document's `source.sha256` (when known). The masses must agree within 2 %."""
    blocks = [b for b in (_block(d) for d in documents) if b is not None]
    if not blocks:
        raise GaitlabError(
            "none of these trials has clinical curves (process them again with this version of gaitlab)"
        )
    masses = [b.mass_kg for b in blocks if b.mass_kg]
    if masses and (max(masses) - min(masses)) > 0.02 * min(masses):
        raise GaitlabError(
            f"these trials were processed with different body masses ({min(masses):.1f}–"
            f"{max(masses):.1f} kg): pool trials of one subject at one visit"
        )
    cycles = [c for b in blocks for c in b.cycles]
    warnings = [w for b in blocks for w in b.warnings]
    return summarise(
        cycles,
        mass_kg=masses[0] if masses else None,
        warnings=warnings,
        n_trials=sum(b.n_trials for b in blocks),
    )


def _block(document: TrialDocument | dict[str, Any] | ClinicalDoc) -> ClinicalDoc | None:
    """The clinical block of a document, its cycles tagged with the document's sha256."""
    if isinstance(document, ClinicalDoc):
        return document
    if isinstance(document, dict):
        block = document.get("clinical")
        found = None if block is None else ClinicalDoc.model_validate(block)
        sha = (document.get("source") or {}).get("sha256")
    else:
        found, sha = getattr(document, "clinical", None), document.source.sha256
    if found is None or sha is None:
        return found
    tagged = [c if c.trial else c.model_copy(update={"trial": sha}) for c in found.cycles]
    return found.model_copy(update={"cycles": tagged})
