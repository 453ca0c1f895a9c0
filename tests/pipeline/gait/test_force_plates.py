"""Force plates: GRF sign, baseline removal, COP and free moment (frame-free), CSV centre recovery."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from gaitlab.pipeline.gait.axes import LabAxes
from gaitlab.pipeline.gait.force_plates import (
    centre_from_cop,
    correct_plate,
    estimate_baseline,
    plate_forces,
    plate_normal,
)
from gaitlab.pipeline.io.trial import PlateRecord

from gait_synth import ORIENTATIONS, make_walk, real_path

RATE_HZ = 1000.0


def _wrench_plate(cop_mm, load_N, free_Nmm, up, centre, corners=None, baseline=(0.0, 0.0, 0.0)):
    """A PlateRecord whose moment about `centre` is exactly (cop − centre) × load + free·up."""
    moment = np.cross(cop_mm - centre, load_N) + free_Nmm[:, None] * up
    return PlateRecord(
        index=1,
        force_N=load_N + baseline,
        moment_Nmm=moment,
        cop_mm=cop_mm,
        free_moment_Nmm=np.zeros_like(load_N),
        corners_mm=corners,
        centre_mm=centre,
    )


@pytest.mark.parametrize("vertical", ["+z", "+y", "-y"])
def test_cop_and_free_moment_are_recovered_from_the_wrench(vertical):
    axes = LabAxes(vertical=vertical, progression="+x")
    up = axes.vertical_unit
    n = 400
    rng = np.random.default_rng(1)
    centre = np.array([200.0, 0.0, 300.0]) * (1 - np.abs(up)) + 5.0 * up
    on_surface = rng.uniform(-150, 150, (n, 3)) * (1 - np.abs(up))
    cop = centre + on_surface
    load = rng.uniform(-80, 80, (n, 3)) * (1 - np.abs(up)) - np.outer(rng.uniform(300, 900, n), up)
    free = rng.uniform(-3000, 3000, n)
    plate = correct_plate(_wrench_plate(cop, load, free, up, centre), RATE_HZ, axes)
    assert np.allclose(plate.grf_N, -load)  # on the body = − load on plate
    assert np.all(plate.vertical_N > 0)
    assert np.allclose(plate.cop_mm, cop, atol=1e-9)
    # free moment on the body = − free moment of the load
    assert np.allclose(plate.free_moment_Nmm @ up, -free, atol=1e-6)


def test_baseline_of_a_plate_sitting_at_40_N_is_removed_and_the_cop_corrected():
    axes = LabAxes(vertical="+z", progression="+x")
    walk = make_walk("z-up +x", baseline_N=40.0)
    plate2 = walk.trial.plates[1]
    corrected = correct_plate(plate2, walk.trial.analog_rate_hz, axes)
    assert corrected.baseline.force_N @ axes.vertical_unit == pytest.approx(-40.0, abs=1e-6)
    assert corrected.baseline.n_windows > 10
    clean = correct_plate(make_walk("z-up +x").trial.plates[1], walk.trial.analog_rate_hz, axes)
    assert np.allclose(corrected.grf_N, clean.grf_N, atol=1e-6)
    loaded = clean.vertical_N > 50
    assert np.allclose(corrected.cop_mm[loaded], clean.cop_mm[loaded], atol=1e-6)
    # the COP from the uncorrected force is pulled towards the plate centre by centimetres
    up = axes.vertical_unit
    raw_r = np.cross(up, plate2.moment_Nmm) / (plate2.force_N @ up)[:, None]
    raw_error = np.linalg.norm(plate2.centre_mm + raw_r - clean.cop_mm, axis=1)[loaded]
    assert raw_error.max() > 20.0


def test_baseline_estimate_ignores_loading_ramps_and_takes_the_dominant_quiet_level():
    up = np.array([0.0, 0.0, 1.0])
    t = np.arange(3000) / RATE_HZ
    load = np.zeros((t.size, 3))
    load[:, 2] = -(25.0 + np.random.default_rng(0).normal(0, 0.5, t.size))
    step = (t > 1.0) & (t < 1.6)
    load[step, 2] -= 700 * np.sin(np.pi * (t[step] - 1.0) / 0.6)
    baseline = estimate_baseline(load, np.zeros_like(load), up, RATE_HZ)
    assert -(baseline.force_N @ up) == pytest.approx(25.0, abs=0.3)
    assert "quiet unloaded" in baseline.description


def test_a_plate_loaded_throughout_keeps_its_signal_and_says_so():
    up = np.array([0.0, 0.0, 1.0])
    load = np.tile([0.0, 0.0, -600.0], (2000, 1))
    baseline = estimate_baseline(load, np.zeros_like(load), up, RATE_HZ)
    assert baseline.n_windows == 0 and np.all(baseline.force_N == 0)
    assert "loaded throughout" in baseline.description


def test_plate_normal_points_up_whatever_the_corner_order():
    corners = np.array([[0, 0, 0], [400, 0, 0], [400, 600, 0], [0, 600, 0]], float)
    up = np.array([0.0, 0.0, 1.0])
    assert np.allclose(plate_normal(corners, up), up)
    assert np.allclose(plate_normal(corners[::-1], up), up)
    assert np.allclose(plate_normal(None, up), up)


@pytest.mark.parametrize("orientation", sorted(ORIENTATIONS))
def test_csv_plate_without_corners_recovers_its_centre_from_cop_and_moment(orientation):
    walk = make_walk(orientation)
    plate = walk.trial.plates[0]
    up = {"z": 2, "y": 1}[orientation[0]]
    unit = np.eye(3)[up]
    centre = centre_from_cop(plate.cop_mm, plate.moment_Nmm, plate.force_N, unit)
    assert np.allclose(centre, plate.centre_mm, atol=1e-6)
    # a moment about some other point (here 40 mm under the surface) is refused, not misused
    offset = plate.moment_Nmm + np.cross(-40.0 * unit, plate.force_N)
    assert centre_from_cop(plate.cop_mm, offset, plate.force_N, unit) is None


def test_real_plates_match_ezc3d_cop_where_the_baseline_is_zero():
    import ezc3d

    from gaitlab.pipeline.io.read import read_trial

    path = real_path("walk.c3d")
    trial = read_trial(path)
    axes = LabAxes(vertical="+z", progression="+y")
    reference = ezc3d.c3d(str(path), extract_forceplat_data=True)["data"]["platform"]
    for plate, raw in zip(plate_forces(trial, axes), reference, strict=True):
        loaded = plate.vertical_N > 50
        assert np.allclose(plate.grf_N, raw["force"].T, atol=1e-3)
        if loaded.any():
            assert np.allclose(plate.cop_mm[loaded], raw["center_of_pressure"].T[loaded], atol=1e-6)
        assert abs(plate.baseline.force_N @ axes.vertical_unit) < 1.0


def test_real_plate_vertical_force_peaks_near_body_weight():
    """Physics: a walking foot's vertical GRF peaks at ~ 1.0–1.4 body weights (walk.c3d: 73.4 kg)."""
    from gaitlab.pipeline.io.read import read_trial

    trial = read_trial(real_path("walk.c3d"))
    axes = LabAxes(vertical="+z", progression="+y")
    weight_N = trial.subject.mass_kg * 9.81
    peaks = [p.vertical_N.max() / weight_N for p in plate_forces(trial, axes) if p.vertical_N.max() > 100]
    assert len(peaks) == 3 and all(1.0 < peak < 1.45 for peak in peaks)


def test_plate_forces_of_a_trial_without_plates_is_empty():
    walk = make_walk(with_plates=False)
    assert plate_forces(dataclasses.replace(walk.trial), LabAxes("+z", "+x")) == ()


def test_plates_stored_as_the_reaction_are_negated_and_say_so():
    walk = make_walk("y-up -x")
    axes = LabAxes("+y", "-x")
    reaction = tuple(
        dataclasses.replace(p, force_N=-p.force_N, moment_Nmm=-p.moment_Nmm) for p in walk.trial.plates
    )
    flipped = plate_forces(dataclasses.replace(walk.trial, plates=reaction), axes)
    normal = plate_forces(walk.trial, axes)
    assert all(p.sign_flipped for p in flipped) and not any(p.sign_flipped for p in normal)
    for a, b in zip(flipped, normal, strict=True):
        assert np.allclose(a.grf_N, b.grf_N) and np.allclose(a.cop_mm, b.cop_mm, equal_nan=True)


def test_foot_grf_sums_its_plates_and_is_unknown_where_it_cannot_be_split():
    from gaitlab.pipeline.body.subject_size import SubjectSize
    from gaitlab.pipeline.gait.contacts import detect_contacts, foot_markers_from
    from gaitlab.pipeline.kinetics.foot_grf import body_weight, foot_grf_N

    from gait_synth import Markers

    walk = make_walk("z-up +x", two_feet_on_plate=True)
    axes = LabAxes("+z", "+x")
    plates = plate_forces(walk.trial, axes)
    contacts = detect_contacts(plates, foot_markers_from(Markers(walk.trial)), 100.0, axes)
    t = np.array([0.05, 0.30, 0.65, 1.30])  # swing, R on plate 1 (+2), shared plate 2, R on 3
    left = foot_grf_N("left", t, contacts, plates, on_ground=np.array([False, False, True, False]))
    right = foot_grf_N("right", t, contacts, plates, on_ground=np.array([False, True, True, True]))
    assert np.all(left[0] == 0) and np.isnan(left[2]).all()  # plate 2 is shared from the start
    assert right[3, 2] > 100 and np.all(left[3] == 0)
    assert body_weight(SubjectSize(mass_kg=80.0, mass_source="subject"), np.array([1.0])).source == "subject"
    assert body_weight(
        SubjectSize(mass_kg=70.0, mass_source="static"), np.array([1.0])
    ).newton == pytest.approx(686.7)
    estimate = body_weight(SubjectSize(), np.array([650.0, 700.0, 750.0]))
    assert (estimate.source, estimate.newton) == ("single_support_force", 700.0)
    assert body_weight(SubjectSize(), np.array([np.nan])) is None
