"""Contacts: hysteresis intervals, foot assignment, clean flags — synthetic and the SOURCES.md table."""

from __future__ import annotations

import dataclasses
import functools
import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gaitlab.pipeline.gait.axes import detect_lab_axes
from gaitlab.pipeline.gait.contacts import OFF_N, ON_N, detect_contacts, foot_markers_from, load_intervals
from gaitlab.pipeline.gait.force_plates import plate_forces

from gait_synth import ORIENTATIONS, STANCE_S, Markers, make_walk, real_path


def _contacts(trial, markers, drop_corners=False):
    axes = detect_lab_axes(trial, markers)
    plates = plate_forces(trial, axes)
    if drop_corners:  # as after a Nexus CSV read: no outline, COP-to-foot check instead
        plates = tuple(dataclasses.replace(p, corners_mm=None) for p in plates)
    return detect_contacts(plates, foot_markers_from(markers), trial.marker_rate_hz, axes)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.integers(1, 200), st.floats(-20.0, 900.0)), min_size=1, max_size=30))
def test_load_intervals_are_disjoint_long_enough_and_really_loaded(pieces):
    force = np.concatenate([np.full(n, value) for n, value in pieces])
    rate = 1000.0
    intervals = load_intervals(force, rate)
    for first, last in intervals:
        assert last - first + 1 >= 0.05 * rate
        assert (force[first : last + 1] > OFF_N).all() and (force[first : last + 1] > ON_N).any()
        assert first == 0 or force[first - 1] <= OFF_N
        assert last == force.size - 1 or force[last + 1] <= OFF_N
    assert all(a[1] < b[0] for a, b in itertools.pairwise(intervals))


def test_hysteresis_switches_on_above_on_and_off_below_off():
    rate = 1000.0
    force = np.zeros(1000)
    force[100:400] = 300.0
    force[400:420] = 15.0  # between the thresholds: still the same contact
    force[500:520] = 15.0  # never above ON_N: not a contact
    force[600:630] = 200.0  # 30 ms: too short
    assert OFF_N < 15.0 < ON_N
    assert load_intervals(force, rate) == [(100, 419)]


@pytest.mark.parametrize("orientation", sorted(ORIENTATIONS))
def test_synthetic_contacts_have_the_true_times_feet_and_flags(orientation):
    walk = make_walk(orientation)
    contacts = _contacts(walk.trial, Markers(walk.trial))
    assert len(contacts) == len(walk.contacts)
    for contact, (side, start_s, end_s, plate) in zip(contacts, walk.contacts, strict=True):
        assert (contact.plate, contact.side) == (plate, side)
        # half-sine of 800 N crosses 10 N 2.5 ms after the true contact
        assert contact.start_s == pytest.approx(start_s, abs=0.004)
        if end_s < 2.0:
            assert contact.end_s == pytest.approx(end_s, abs=0.004) and contact.clean
        else:
            assert contact.end_s is None and not contact.clean
            assert "ends with the plate loaded" in contact.reason


def test_a_40_N_baseline_does_not_change_the_contacts():
    plain = make_walk("z-up +x")
    drifted = make_walk("z-up +x", baseline_N=40.0)
    assert _contacts(plain.trial, Markers(plain.trial)) == _contacts(drifted.trial, Markers(drifted.trial))


@pytest.mark.parametrize("drop_corners", [False, True])
def test_two_feet_on_one_plate_is_not_clean(drop_corners):
    walk = make_walk("z-up +x", two_feet_on_plate=True)
    contacts = _contacts(walk.trial, Markers(walk.trial), drop_corners)
    shared = next(c for c in contacts if c.plate == 2)
    assert not shared.clean and not shared.clean_start
    assert all(c.clean for c in contacts if c.plate in (1, 3))


def test_without_foot_markers_the_side_is_unknown_and_not_clean():
    walk = make_walk("z-up +x")

    class NoFeet(Markers):
        def __init__(self, trial):
            super().__init__(trial)
            self.positions_mm = {k: v for k, v in self.positions_mm.items() if k[1:] in ("ASI", "PSI")}

    contacts = _contacts(walk.trial, NoFeet(walk.trial))
    assert contacts and all(c.side is None and not c.clean for c in contacts)


# --- the truth table of ../shared/data/real/SOURCES.md ----------------------------------------
# (plate, side, start_s, end_s or None, clean); times as SOURCES.md gives them (2 decimals; its
# end times use a slightly higher threshold than OFF_N on slow toe-off tails, so ±0.03 s).
SOURCES_TABLE = {
    "walk.c3d": [
        (4, "right", 0.14, 0.84, True),
        (2, "left", 0.70, 1.37, True),
        (1, "right", 1.23, None, False),
    ],
    "PiG_Motion3_FF.c3d": [
        (1, "left", None, None, True),
        (2, "right", None, None, True),
        (3, "left", None, None, True),
    ],
    "Qualisys.c3d": [(1, "left", 0.07, 0.61, True), (2, "right", 0.54, 1.12, True)],
    "PlugInC3D.c3d": [(1, "right", None, None, True), (2, "left", None, None, True)],
}


@functools.cache
def _real(name):
    from gaitlab.pipeline.io.read import read_trial
    from gaitlab.pipeline.kinematics.markers import resolve_markers

    trial = read_trial(real_path(name))
    return trial, resolve_markers(trial)


@pytest.mark.parametrize("drop_corners", [False, True], ids=["c3d-corners", "no-corners"])
@pytest.mark.parametrize("name", sorted(SOURCES_TABLE))
def test_real_contacts_reproduce_the_sources_table(name, drop_corners):
    trial, markers = _real(name)
    contacts = _contacts(trial, markers, drop_corners)
    expected = SOURCES_TABLE[name]
    assert [(c.plate, c.side, c.clean) for c in contacts] == [(p, s, k) for p, s, _, _, k in expected]
    for contact, (_, _, start_s, end_s, _) in zip(contacts, expected, strict=True):
        if start_s is not None:
            assert contact.start_s == pytest.approx(start_s, abs=0.03)
        if end_s is not None:
            assert contact.end_s == pytest.approx(end_s, abs=0.03)
        elif name == "walk.c3d":
            assert contact.end_s is None


def test_walk_fp1_is_shared_by_the_left_heel_near_1_8_s():
    trial, markers = _real("walk.c3d")
    fp1 = next(c for c in _contacts(trial, markers) if c.plate == 1)
    assert "left foot is also on the plate" in fp1.reason
    assert 1.75 <= fp1.shared_from_s <= 1.85
    assert fp1.clean_start and not fp1.clean_end  # its landing is still a clean event


def test_fp3_of_walk_is_never_loaded():
    trial, markers = _real("walk.c3d")
    assert all(c.plate != 3 for c in _contacts(trial, markers))


def test_real_contact_durations_are_stances():
    """Physics: a walking stance lasts 0.5–0.9 s at these speeds."""
    for name in SOURCES_TABLE:
        trial, markers = _real(name)
        for contact in _contacts(trial, markers):
            if contact.end_s is not None and contact.start_s > 0:
                assert 0.45 < contact.end_s - contact.start_s < 0.9, (name, contact)
    assert 0.5 < STANCE_S < 0.9
