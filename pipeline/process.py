"""`process_trial`: one walking trial → the `gaitlab.trial.v1` document (contract `gaitlab process`).

A thin composition of the steps of the data flow (architecture.md), each in its own module:

    read_trial            file → Trial                                  gaitlab.pipeline.io.read
    subject_size          height and mass: given, else the files'       gaitlab.pipeline.body.subject_size
    resolve_markers       labels → canonical markers                    gaitlab.pipeline.kinematics.markers
    detect_lab_axes       up and progression                            gaitlab.pipeline.gait.axes
    plate_forces          baseline-corrected GRF, COP, free moment      gaitlab.pipeline.gait.force_plates
    detect_contacts       plate contacts, foot, clean                   gaitlab.pipeline.gait.contacts
    detect_events         foot contact / toe-off per foot               gaitlab.pipeline.gait.events
    find_half_cycle       the thesis's half cycle (§6.3.7)              gaitlab.pipeline.gait.half_cycle
    pelvis_dimensions     PW, PD (static trial when given)              gaitlab.pipeline.kinematics.pelvis
    hip_centres_mm        Harrington / Davis                            gaitlab.pipeline.kinematics.hip_centres
    joint_centres_mm      knee, ankle, met, heel                        gaitlab.pipeline.kinematics.joint_centres
    window_document       sagittal + normalised channels               gaitlab.pipeline.window
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gaitlab.pipeline.body.subject_size import SubjectSize, subject_size
from gaitlab.pipeline.clinical.curves import clinical_block
from gaitlab.pipeline.documents.trial import (
    ContactDoc,
    CycleDoc,
    EventDoc,
    HipCentresDoc,
    LabAxesDoc,
    Pelvis,
    Source,
    TrialDocument,
    points_json,
)
from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.gait.analysis import GaitAnalysis
from gaitlab.pipeline.gait.axes import PELVIS_NAMES, LabAxes, detect_lab_axes, nanmean_quiet
from gaitlab.pipeline.gait.contacts import detect_contacts, foot_markers_from
from gaitlab.pipeline.gait.events import detect_events
from gaitlab.pipeline.gait.force_plates import plate_forces
from gaitlab.pipeline.gait.half_cycle import find_half_cycle
from gaitlab.pipeline.io.read import read_trial
from gaitlab.pipeline.io.trial import Trial
from gaitlab.pipeline.kinematics.hip_centres import HipCentres, hip_centres_mm
from gaitlab.pipeline.kinematics.joint_centres import JointCentres, joint_centres_mm
from gaitlab.pipeline.kinematics.markers import MarkerSet, foot_notes, resolve_markers
from gaitlab.pipeline.kinematics.pelvis import pelvis_dimensions
from gaitlab.pipeline.kinematics.sagittal import floor_height_mm
from gaitlab.pipeline.window import WindowInputs, window_document

HIP_METHODS = ("harrington", "davis")
BASELINE_WARN_N = 5.0
MIN_WALK_TRAVEL_MM = 300.0


def process_trial(
    path: str | os.PathLike,
    *,
    static_path: str | os.PathLike | None = None,
    marker_map: dict[str, str] | None = None,
    hip_method: str = "harrington",
    subject_height_mm: float | None = None,
    subject_mass_kg: float | None = None,
    timeout_s: float = 60.0,
) -> TrialDocument:
    """Process a walking trial (C3D or Nexus CSV) into a `TrialDocument` (see module docstring).

    `static_path`: the subject's static trial (pelvis width/depth, HAT CM height, mass);
    `marker_map`: canonical name → file label overrides; `hip_method`: "harrington" | "davis";
    `subject_height_mm`, `subject_mass_kg`: the subject's (e.g. the subject document's), used in
    place of the files' for everything that needs them (`gaitlab.pipeline.body.subject_size`).
    Every user-fixable problem is a GaitlabError.
    """
    trial = read_trial(path, timeout_s=timeout_s)
    static = read_trial(static_path, timeout_s=timeout_s) if static_path else None
    return process_read_trial(
        trial,
        path,
        static_trial=static,
        marker_map=marker_map,
        hip_method=hip_method,
        subject_height_mm=subject_height_mm,
        subject_mass_kg=subject_mass_kg,
    )


@dataclass(frozen=True)
class PreparedTrial:
    """The steps before the window: subject size, markers, gait, pelvis, hips, joint centres."""

    size: SubjectSize
    size_warnings: list[str]
    markers: MarkerSet
    gait: GaitAnalysis
    static: tuple | None  # (Trial, MarkerSet) of the static trial
    pelvis_doc: Pelvis
    leg_length_mm: float | None
    hips: HipCentres
    joints: JointCentres  # lab frame


def prepare_trial(
    trial: Trial,
    *,
    static_trial: Trial | None = None,
    marker_map: dict[str, str] | None = None,
    hip_method: str = "harrington",
    subject_height_mm: float | None = None,
    subject_mass_kg: float | None = None,
) -> PreparedTrial:
    """Everything `process_read_trial` computes before the half-cycle window (exports reuse it)."""
    if hip_method not in HIP_METHODS:
        raise GaitlabError(f"unknown hip-centre method {hip_method!r}; use one of {', '.join(HIP_METHODS)}")
    size, size_warnings = subject_size(
        trial, static_trial, subject_height_mm=subject_height_mm, subject_mass_kg=subject_mass_kg
    )
    markers = resolve_markers(trial, marker_map)
    gait = analyse_gait(trial, markers)
    static = (static_trial, resolve_markers(static_trial, marker_map)) if static_trial else None
    pelvis, pelvis_doc = _pelvis(markers, static, hip_method)
    leg_length_mm = _leg_length_mm(trial, static)
    hips = hip_centres_mm(markers, pelvis, method=hip_method, leg_length_mm=leg_length_mm)
    joints = joint_centres_mm(markers, hips, gait.axes)
    return PreparedTrial(size, size_warnings, markers, gait, static, pelvis_doc, leg_length_mm, hips, joints)


def process_read_trial(
    trial: Trial,
    path: str | os.PathLike,
    *,
    static_trial: Trial | None = None,
    marker_map: dict[str, str] | None = None,
    hip_method: str = "harrington",
    subject_height_mm: float | None = None,
    subject_mass_kg: float | None = None,
) -> TrialDocument:
    """`process_trial` after reading: `trial` was read from `path` (hashed for `source`)."""
    prepared = prepare_trial(
        trial,
        static_trial=static_trial,
        marker_map=marker_map,
        hip_method=hip_method,
        subject_height_mm=subject_height_mm,
        subject_mass_kg=subject_mass_kg,
    )
    size, markers, gait, joints = prepared.size, prepared.markers, prepared.gait, prepared.joints
    warnings = list(trial.warnings) + prepared.size_warnings + list(markers.notes) + foot_notes(markers)
    warnings += joints.warnings
    warnings += gait_warnings(gait)
    window = None
    if gait.half_cycle.cycle is not None:
        window = window_document(
            WindowInputs(
                trial=trial,
                static=prepared.static,
                markers=markers,
                axes=gait.axes,
                cycle=gait.half_cycle.cycle,
                joints=joints,
                contacts=gait.contacts,
                plates=gait.plates,
                floor_mm=gait.floor_mm,
                pelvis_centre_mm=pelvis_centre_mm(markers),
                hip_method=hip_method,
                leg_length_mm=prepared.leg_length_mm,
                size=size,
            )
        )
        warnings += window.warnings
    clinical = _clinical(trial, markers, gait, joints, size, window)
    return _document(
        path, trial, markers, gait, prepared.pelvis_doc, prepared.hips, window, warnings, clinical
    )


def _clinical(trial, markers, gait, joints, size, window):
    """The `clinical` block (full cycles per side, gaitlab.pipeline.clinical.curves); the mass is
    the subject's, else the window's single-support body-weight estimate / g."""
    mass_kg = size.mass_kg
    if not mass_kg and window is not None and window.body_weight is not None:
        mass_kg = window.body_weight.newton / 9.81
    return clinical_block(
        trial,
        markers,
        gait,
        joints,
        mass_kg=mass_kg,
        height_mm=size.height_mm,
        floor_mm=floor_mm(trial, gait, markers),
    )


def floor_mm(trial: Trial, gait: GaitAnalysis, markers) -> float:
    """The floor along the lab vertical: the plates' surface, else the lowest foot marker."""
    return (
        gait.floor_mm if gait.floor_mm is not None else floor_height_mm(trial, gait.axes, markers).height_mm
    )


def analyse_gait(trial: Trial, markers) -> GaitAnalysis:
    """Axes, plates, contacts, events and the half cycle of one trial."""
    axes = detect_lab_axes(trial, markers)
    plates = plate_forces(trial, axes)
    feet = foot_markers_from(markers)
    contacts = detect_contacts(plates, feet, trial.marker_rate_hz, axes)
    events = detect_events(contacts, feet, pelvis_centre_mm(markers), trial.time_s, axes, trial.events)
    heights = [p.surface_height_mm for p in plates if p.surface_height_mm is not None]
    floor = float(np.median(heights)) if heights else None
    last_s = float(trial.time_s[-1]) if trial.n_frames else 0.0
    inside = [e for e in events if 0.0 <= e.time_s <= last_s]  # the window needs marker frames
    return GaitAnalysis(
        axes,
        plates,
        contacts,
        events,
        find_half_cycle(inside),
        floor,
        _travel_mm(pelvis_centre_mm(markers), axes),
    )


def _travel_mm(pelvis_mm: np.ndarray | None, axes: LabAxes) -> float | None:
    if pelvis_mm is None:
        return None
    along = pelvis_mm @ axes.progression_unit
    seen = along[np.isfinite(along)]
    return float(abs(seen[-1] - seen[0])) if seen.size >= 2 else None


def pelvis_centre_mm(markers) -> np.ndarray | None:
    """(n_frames, 3) mean of the pelvis markers present, or None."""
    tracks = [markers.positions_mm[n] for n in PELVIS_NAMES if n in markers.positions_mm]
    if not tracks:
        return None
    return nanmean_quiet(np.stack(tracks), axis=0)  # over (n_markers, n_frames, 3)


def gait_warnings(gait: GaitAnalysis) -> list[str]:
    """What the user should know about the plates, contacts and events."""
    out = []
    if any(plate.sign_flipped for plate in gait.plates):
        out.append(
            "the file's plate forces point up under the feet (the reaction, not the load on "
            "the plates): negated to the usual convention"
        )
    for plate in gait.plates:
        if (
            plate.baseline.n_windows == 0
            or abs(plate.baseline.force_N @ gait.axes.vertical_unit) > BASELINE_WARN_N
        ):
            out.append(f"force plate {plate.index}: baseline {plate.baseline.description}")
    for contact in gait.contacts:
        if not contact.clean:
            out.append(
                f"force plate {contact.plate} contact at {contact.start_s:.2f} s is not "
                f"clean: {contact.reason}"
            )
    sources = {event.source for event in gait.events}
    if "kinematic" in sources:
        out.append(
            "some events come from marker kinematics (Zeni coordinate method, "
            "bias-corrected), not from force plates: timing error ~ 20–30 ms"
        )
    if "file" in sources:
        out.append("some events are the file's own events (no plate or marker detection)")
    if gait.half_cycle.cycle is None:
        out.append(f"no half cycle: {gait.half_cycle.error}")
    if gait.pelvis_travel_mm is not None and gait.pelvis_travel_mm < MIN_WALK_TRAVEL_MM:
        out.append(
            f"the pelvis travels only {gait.pelvis_travel_mm:.0f} mm: is this a walking "
            "trial (a static trial goes with --static)?"
        )
    return out


def _pelvis(markers, static, hip_method):
    """PW/PD from the static trial when given (thesis §6.3.7), else the walking trial's median."""
    source_markers, origin = (static[1], "static") if static else (markers, "walking")
    pelvis = pelvis_dimensions(source_markers)
    return pelvis, Pelvis(
        width_mm=pelvis.width_mm, depth_mm=pelvis.depth_mm, hip_centre_method=hip_method, from_trial=origin
    )


def _leg_length_mm(trial: Trial, static) -> float | None:
    """Mean measured leg length (PROCESSING), walking trial first, then the static trial."""
    for subject in (trial.subject, static[0].subject if static else None):
        if subject is None:
            continue
        lengths = [v for v in (subject.leg_length_left_mm, subject.leg_length_right_mm) if v]
        if lengths:
            return float(np.mean(lengths))
    return None


def file_sha256(path: str | os.PathLike) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as stream:
        for block in iter(lambda: stream.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _document(path, trial, markers, gait, pelvis_doc, hips, window, warnings, clinical=None) -> TrialDocument:
    cycle = gait.half_cycle.cycle
    return TrialDocument(
        source=Source(path=str(Path(path)), sha256=file_sha256(path), format=trial.source_format),
        marker_rate_hz=trial.marker_rate_hz,
        analog_rate_hz=trial.analog_rate_hz,
        lab_axes=LabAxesDoc(vertical=gait.axes.vertical, progression=gait.axes.progression),
        markers_used=dict(markers.labels),
        marker_convention=markers.convention,
        pelvis=pelvis_doc,
        filter=None,
        time_s=trial.time_s.tolist(),
        hip_centres_mm=HipCentresDoc(left=points_json(hips.left), right=points_json(hips.right)),
        contacts=[
            ContactDoc(
                plate=c.plate, side=c.side, start_s=c.start_s, end_s=c.end_s, clean=c.clean, reason=c.reason
            )
            for c in gait.contacts
        ],
        events=[
            EventDoc(side=e.side, kind=e.kind, time_s=e.time_s, source=e.source, plate=e.plate)
            for e in gait.events
        ],
        cycle=None
        if cycle is None
        else CycleDoc(
            lead_side=cycle.lead_side,
            start_s=cycle.start_s,
            toe_off_s=cycle.toe_off_s,
            end_s=cycle.end_s,
            sources=list(cycle.sources),
        ),
        cycle_error=gait.half_cycle.error,
        sagittal=window.sagittal if window else None,
        normalised=window.normalised if window else None,
        body_weight=window.body_weight if window else None,
        speed_m_s=window.speed_m_s if window else None,
        cadence_steps_min=window.cadence_steps_min if window else None,
        moments_filter=window.moments_filter if window else None,
        warnings=list(dict.fromkeys(warnings)),
        clinical=clinical,
    )
