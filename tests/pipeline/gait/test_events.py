"""Events: plate events, Zeni kinematic events (calibrated on plates), the file's events as fallback."""

from __future__ import annotations

import functools
import itertools

import numpy as np
import pytest

from gaitlab.pipeline.gait.axes import detect_lab_axes
from gaitlab.pipeline.gait.contacts import OFF_N, ON_N, detect_contacts, foot_markers_from
from gaitlab.pipeline.gait.events import GaitEvent, combine_events, detect_events, plate_events, zeni_events
from gaitlab.pipeline.gait.force_plates import plate_forces
from gaitlab.pipeline.io.trial import FileEvent
from gaitlab.pipeline.process import pelvis_centre_mm

from gait_synth import CONTACTS, STANCE_S, Markers, make_walk, real_path

REAL = ("walk.c3d", "PiG_Motion3_FF.c3d", "PlugInC3D.c3d", "Qualisys.c3d")


def _analyse(trial, markers):
    axes = detect_lab_axes(trial, markers)
    plates = plate_forces(trial, axes)
    feet = foot_markers_from(markers)
    contacts = detect_contacts(plates, feet, trial.marker_rate_hz, axes)
    return axes, plates, contacts, feet


def test_synthetic_plate_events_are_the_contact_edges():
    walk = make_walk("y-up -x")
    _, _, contacts, _ = _analyse(walk.trial, Markers(walk.trial))
    events = plate_events(contacts)
    contacts_fc = sorted((e.side, round(e.time_s, 2)) for e in events if e.kind == "foot_contact")
    assert contacts_fc == sorted((side, t0) for side, t0 in CONTACTS)
    toe_offs = sorted((e.side, round(e.time_s, 2)) for e in events if e.kind == "toe_off")
    assert toe_offs == sorted((s, round(t0 + STANCE_S, 2)) for s, t0 in CONTACTS if t0 + STANCE_S < 2.0)
    assert all(e.source == "force_plate" and e.plate for e in events)


def test_combine_prefers_plates_then_kinematics_then_the_file():
    plate = [GaitEvent("left", "foot_contact", 1.00, "force_plate", 2)]
    kinematic = [
        GaitEvent("left", "foot_contact", 1.04, "kinematic"),  # the same event: dropped
        GaitEvent("left", "foot_contact", 2.10, "kinematic"),
    ]
    file_events = [
        FileEvent("left", "foot_contact", 2.12),  # kinematics cover it
        FileEvent("right", "toe_off", 1.20),
    ]  # nothing else has it
    events = combine_events(plate, kinematic, file_events)
    assert [(e.time_s, e.source) for e in events] == [
        (1.00, "force_plate"),
        (1.20, "file"),
        (2.10, "kinematic"),
    ]


def test_without_foot_or_pelvis_markers_the_file_events_are_used():
    walk = make_walk("z-up +x", with_plates=False)
    events = detect_events(
        [], {}, None, walk.trial.time_s, detect_lab_axes(walk.trial, None), walk.trial.events
    )
    assert [(e.side, e.time_s, e.source) for e in events] == [(s, t, "file") for s, t in CONTACTS]


@functools.cache
def _real(name):
    from gaitlab.pipeline.io.read import read_trial
    from gaitlab.pipeline.kinematics.markers import resolve_markers

    trial = read_trial(real_path(name))
    markers = resolve_markers(trial)
    return trial, markers, _analyse(trial, markers)


@pytest.mark.parametrize("name", REAL)
def test_real_plate_events_sit_on_the_raw_force_edges(name):
    """Independent of the pipeline: read the stored load and check each edge (foot contact = the
    first sample over the threshold, toe-off = the last)."""
    trial, _, (axes, _plates, contacts, _) = _real(name)
    rate = trial.analog_rate_hz
    by_index = {p.index: p for p in trial.plates}
    for event in plate_events(contacts):
        raw = -(by_index[event.plate].force_N @ axes.vertical_unit)
        i = int(round(event.time_s * rate))
        ms = rate / 1000.0
        before, after = raw[max(i - int(5 * ms), 0) : i], raw[i + 1 : i + 1 + int(5 * ms)]
        assert raw[i] > OFF_N - 1.0
        if event.kind == "foot_contact":  # quiet just before, a foot's load just after
            assert before.max() < ON_N and raw[i : i + int(100 * ms)].max() > 200.0
        else:  # a foot's load just before, quiet just after
            assert after.max() < ON_N and raw[i - int(150 * ms) : i].max() > 200.0


def _kinematic_errors():
    errors = {"foot_contact": [], "toe_off": []}
    for name in REAL:
        trial, markers, (axes, _, contacts, feet) = _real(name)
        kinematic = zeni_events(feet, pelvis_centre_mm(markers), trial.time_s, axes)
        for event in plate_events(contacts):
            near = [
                k.time_s - event.time_s
                for k in kinematic
                if (k.side, k.kind) == (event.side, event.kind) and abs(k.time_s - event.time_s) < 0.15
            ]
            assert len(near) <= 1, (name, event)
            errors[event.kind].extend(near)  # none: the heel/toe peak fell outside the trial
    return {kind: np.array(values) for kind, values in errors.items()}


def test_kinematic_events_match_plates_after_the_calibrated_offset():
    """Zeni vs plate on the 4 real files (9 contacts, 9 toe-offs); docs/processing.md quotes these."""
    errors = _kinematic_errors()
    for kind, error in errors.items():
        assert error.size >= 8
        assert abs(error.mean()) < 0.01, kind  # the offset removes the bias
        assert error.std() < 0.03, kind
        assert np.abs(error).max() < 0.07, kind  # PlugInC3D (60 Hz): +64 ms


def test_file_events_of_walk_agree_with_its_plates():
    """Nexus wrote walk.c3d's events from the same plates: same times within 10 ms (this also checks
    the reader's event-time origin)."""
    trial, _, (_, _, contacts, _) = _real("walk.c3d")
    for event in plate_events(contacts):
        match = [
            f
            for f in trial.events
            if (f.side, f.kind) == (event.side, event.kind) and abs(f.time_s - event.time_s) < 0.05
        ]
        assert len(match) == 1 and abs(match[0].time_s - event.time_s) < 0.01


@pytest.mark.parametrize("name", REAL)
def test_real_events_alternate_per_foot(name):
    trial, markers, (axes, _, contacts, feet) = _real(name)
    events = detect_events(contacts, feet, pelvis_centre_mm(markers), trial.time_s, axes, trial.events)
    for side in ("left", "right"):
        kinds = [e.kind for e in events if e.side == side]
        assert all(a != b for a, b in itertools.pairwise(kinds)), (side, kinds)
