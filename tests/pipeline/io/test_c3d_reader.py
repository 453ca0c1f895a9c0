"""read_c3d / read_trial on the real C3D files, and ezc3d's plate output checked independently."""

from __future__ import annotations

import numpy as np
import pytest

from gaitlab.pipeline.io.c3d_reader import read_c3d
from gaitlab.pipeline.io.read import read_trial

from data_paths import real_trial_path

REAL_FILES = ("walk.c3d", "PiG_Motion3_FF.c3d", "PiG_Calibration3_FF.c3d", "PlugInC3D.c3d", "Qualisys.c3d")


@pytest.fixture(scope="module")
def walk():
    return read_trial(real_trial_path("walk.c3d"))


def test_walk_rates_shapes_and_subject(walk):
    assert walk.source_format == "c3d"
    assert (walk.marker_rate_hz, walk.analog_rate_hz) == (100.0, 2000.0)
    assert walk.markers_mm.shape == (221, len(walk.marker_labels), 3)
    assert len(walk.marker_descriptions) == len(walk.marker_labels)
    assert walk.subject.mass_kg == pytest.approx(73.4)
    assert (walk.subject.height_mm, walk.subject.leg_length_left_mm, walk.subject.leg_length_right_mm) == (
        1639.0,
        886.0,
        884.0,
    )
    assert len(walk.plates) == 4 and all(p.force_N.shape == (4420, 3) for p in walk.plates)


def test_model_outputs_are_not_markers(walk):
    labels = set(walk.marker_labels)
    assert {"LASI", "RASI", "LPSI", "RPSI", "LHEE", "RTOE", "LTHI2"} <= labels
    for output in ("LHipAngles", "LGroundReactionForce", "LHipPower", "LAnkleMoment", "LKJC"):
        assert output not in labels


def test_walk_events_are_relative_to_the_first_frame(walk):
    # EVENT:TIMES are absolute; the header's first frame is 153 at 100 Hz, so (153 - 1)/100 = 1.52 s
    # is subtracted: the first right foot strike, written at 1.6605 s, is at 0.1405 s.
    first = walk.events[0]
    assert (first.side, first.kind) == ("right", "foot_contact")
    assert first.time_s == pytest.approx(1.6605 - 1.52, abs=1e-6)
    assert len(walk.events) == 8
    assert all(0 <= e.time_s <= walk.n_frames / walk.marker_rate_hz for e in walk.events)


def test_walk_plate_is_loaded_downward_and_contact_matches_sources(walk):
    """SOURCES.md: FP4 carries the right foot 0.14–0.84 s; the load ON the plate points down (−z)."""
    plate = walk.plates[3]
    time_s = np.arange(len(plate.force_N)) / walk.analog_rate_hz
    loaded = plate.force_N[:, 2] < -20.0
    assert time_s[loaded][0] == pytest.approx(0.14, abs=0.02)
    assert time_s[loaded][-1] == pytest.approx(0.84, abs=0.02)
    assert plate.force_N[:, 2].min() < -700  # > body weight at impact
    assert walk.subject.mass_kg * 9.81 * 0.8 < -plate.force_N[:, 2].min() < 2000
    cop = plate.cop_mm[loaded]
    corners = plate.corners_mm
    assert np.all(cop[:, 0] >= corners[:, 0].min() - 1) and np.all(cop[:, 0] <= corners[:, 0].max() + 1)
    assert np.allclose(plate.centre_mm, corners.mean(axis=0))


def _rotation_from_corners(corners):
    x_axis = corners[0] - corners[1]
    z_axis = np.cross(x_axis, corners[0] - corners[3])
    y_axis = np.cross(z_axis, x_axis)
    return np.stack([a / np.linalg.norm(a) for a in (x_axis, y_axis, z_axis)], axis=1)


@pytest.mark.parametrize("name", ["walk.c3d", "Qualisys.c3d", "PiG_Motion3_FF.c3d"])
def test_plates_match_an_independent_type2_computation(name):
    """formulas.md §5 from the raw analog channels: M_s = M_o + F × o, COP = (−M_y, M_x)/F_z."""
    import ezc3d

    path = real_trial_path(name)
    trial = read_c3d(path)
    c3d = ezc3d.c3d(str(path))
    group = c3d["parameters"]["FORCE_PLATFORM"]
    channels = np.asarray(group["CHANNEL"]["value"], dtype=int)
    analogs = c3d["data"]["analogs"][0]
    for k, plate in enumerate(trial.plates):
        raw = analogs[channels[:, k] - 1].T  # (n, 6) plate frame, scaled
        origin = np.asarray(group["ORIGIN"]["value"], dtype=float)[:, k]
        origin = -origin if origin[2] > 0 else origin
        corners = np.asarray(group["CORNERS"]["value"], dtype=float)[:, :, k].T
        rotation = _rotation_from_corners(corners)
        force_plate, moment_surface = raw[:, :3], raw[:, 3:] + np.cross(raw[:, :3], origin)
        # channels are the reaction on the body: the load ON the plate is their negative
        assert np.allclose(plate.force_N, -force_plate @ rotation.T, atol=1e-6)
        assert np.allclose(plate.moment_Nmm, -moment_surface @ rotation.T, atol=1e-3)
        loaded = np.abs(force_plate[:, 2]) > 50
        with np.errstate(divide="ignore", invalid="ignore"):
            cop_plate = (
                np.stack([-moment_surface[:, 1], moment_surface[:, 0], np.zeros(len(raw))], axis=1)
                / force_plate[:, 2:3]
            )
        cop_lab = cop_plate[loaded] @ rotation.T + corners.mean(axis=0)
        assert np.allclose(plate.cop_mm[loaded], cop_lab, atol=1e-6)
        # free moment = moment about the COP: only its plate-normal component is non-zero
        free = plate.moment_Nmm + np.cross(plate.centre_mm - plate.cop_mm, plate.force_N)
        assert np.allclose(plate.free_moment_Nmm[loaded], free[loaded], atol=1e-2)
        assert np.allclose(np.cross(plate.free_moment_Nmm[loaded], rotation[:, 2]), 0, atol=1e-2)


def test_qualisys_medial_markers_and_descriptions():
    trial = read_trial(real_trial_path("Qualisys.c3d"))
    assert trial.marker_rate_hz == 200.0 and trial.analog_rate_hz == 2000.0
    assert {"L_IAS", "L_FME", "L_TAM", "R_FCC"} <= set(trial.marker_labels)
    assert trial.marker_descriptions[trial.marker_labels.index("L_FME")] == "L_FME"
    assert not np.isnan(trial.markers_mm).any()  # SOURCES: 100 % present
    assert len(trial.plates) == 2 and not trial.warnings
    # LHS/RTO/RHS/LTO (Visual3D/QTM style, no contexts) are read; the first left foot contact
    # agrees with the start of FP1's left contact (SOURCES.md: 0.07 s)
    assert [(e.side, e.kind) for e in trial.events[:4]] == [
        ("left", "foot_contact"),
        ("right", "toe_off"),
        ("right", "foot_contact"),
        ("left", "toe_off"),
    ]
    assert trial.events[0].time_s == pytest.approx(0.07, abs=0.005)
    assert trial.plates[0].force_N[:, 2].min() < -700


def test_plugin_gait_zero_points_become_gaps_and_descriptions_are_kept():
    trial = read_trial(real_trial_path("PlugInC3D.c3d"))
    assert trial.marker_rate_hz == 60.0 and trial.subject.mass_kg is None
    assert trial.marker_descriptions[trial.marker_labels.index("SACR")] == "Sacral wand marker"
    xyz = trial.markers_mm
    assert np.isnan(xyz).any()
    assert not np.any(np.all(xyz == 0.0, axis=2))  # (0,0,0) is a gap, never a position
    assert np.array_equal(np.isnan(xyz[..., 0]), np.isnan(xyz[..., 2]))


@pytest.mark.parametrize("name", REAL_FILES)
def test_every_real_file_reads_safely_like_in_process(name):
    path = real_trial_path(name)
    safe, trusting = read_trial(path), read_c3d(path)
    assert safe.marker_labels == trusting.marker_labels
    assert np.array_equal(safe.markers_mm, trusting.markers_mm, equal_nan=True)
    assert safe.events == trusting.events and safe.subject == trusting.subject
    assert len(safe.plates) == len(trusting.plates)
    heights = safe.markers_mm[..., 2]
    assert np.nanmedian(heights) > 0  # all these labs are Z-up


@pytest.mark.parametrize("name", ["walk.c3d", "PlugInC3D.c3d", "PiG_Calibration3_FF.c3d"])
def test_fast_raw_read_equals_the_public_ezc3d_reader(name):
    """read_c3d_raw skips the wrapper's analog conversion; the numbers must be the wrapper's."""
    from gaitlab.pipeline.io import c3d_reader

    path = str(real_trial_path(name))
    fast, public = c3d_reader.read_c3d_raw(path), c3d_reader._read_with_wrapper(path)
    for key in ("marker_rate_hz", "analog_rate_hz", "first_frame0", "n_analog_channels", "warnings"):
        assert fast[key] == public[key], key
    assert np.array_equal(fast["points"], public["points"], equal_nan=True)
    assert np.array_equal(fast["residuals"], public["residuals"])
    assert len(fast["platforms"]) == len(public["platforms"])
    for mine, theirs in zip(fast["platforms"], public["platforms"], strict=True):
        for key in c3d_reader.PLATFORM_ARRAYS:
            assert np.array_equal(mine[key], theirs[key], equal_nan=True), key
        for key in c3d_reader.PLATFORM_UNITS:
            assert mine[key] == theirs[key]
