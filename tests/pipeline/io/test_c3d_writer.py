"""write_c3d → read_c3d gives back the trial: synthetic plates in any orientation, real files."""

from __future__ import annotations

import numpy as np
import pytest

from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.io.c3d_reader import read_c3d
from gaitlab.pipeline.io.c3d_writer import (
    moment_about_centre_Nmm,
    plate_rotation,
    write_c3d,
)
from gaitlab.pipeline.io.read import read_trial
from gaitlab.pipeline.io.trial import FileEvent, PlateRecord, SubjectParameters, Trial

from data_paths import real_trial_path

N_FRAMES, MARKER_HZ, ANALOG_HZ = 40, 100.0, 1000.0
HALF_X_MM, HALF_Y_MM = 200.0, 300.0


def _axes(plate_x, up):
    """Plate frame columns x̂ ŷ ẑ: ẑ points down into the plate (C3D), x̂ horizontal."""
    z_axis = -np.asarray(up, dtype=float)
    x_axis = np.asarray(plate_x, dtype=float) / np.linalg.norm(plate_x)
    return np.stack([x_axis, np.cross(z_axis, x_axis), z_axis], axis=1)


def _plate(index, rotation, centre_mm, n_samples, phase=0.0):
    local = np.array([[1, 1, 0], [-1, 1, 0], [-1, -1, 0], [1, -1, 0]]) * [HALF_X_MM, HALF_Y_MM, 0]
    corners = centre_mm + local @ rotation.T
    t = np.linspace(0, 1, n_samples) + phase
    x_hat, y_hat, up = rotation[:, 0], rotation[:, 1], -rotation[:, 2]
    force = (
        -(400 + 500 * np.sin(np.pi * t))[:, None] * up
        + (80 * np.cos(3 * t))[:, None] * x_hat
        + (-30 * t)[:, None] * y_hat
    )
    cop = (
        centre_mm
        + (0.8 * HALF_X_MM * np.sin(2 * t))[:, None] * x_hat
        + (0.6 * HALF_Y_MM * (t - 0.5))[:, None] * y_hat
    )
    free = (2500 * np.sin(5 * t))[:, None] * up
    moment = moment_about_centre_Nmm(force, cop, centre_mm, free)
    return PlateRecord(
        index=index,
        force_N=force,
        moment_Nmm=moment,
        cop_mm=cop,
        free_moment_Nmm=free,
        corners_mm=corners,
        centre_mm=corners.mean(axis=0),
    )


def _trial(up, plate_x, plate_x_2=None):
    rng = np.random.default_rng(1)
    markers = 500 + 300 * rng.standard_normal((N_FRAMES, 3, 3))
    markers[5:9, 1] = np.nan
    n_samples = int(N_FRAMES * ANALOG_HZ / MARKER_HZ)
    along = np.asarray(plate_x, dtype=float)
    plates = (
        _plate(1, _axes(plate_x, up), np.array([10.0, 20.0, 0.0]) + 0 * along, n_samples),
        _plate(
            2,
            _axes(plate_x_2 if plate_x_2 is not None else plate_x, up),
            700.0 * along / np.linalg.norm(along) + 5.0 * np.asarray(up),
            n_samples,
            0.3,
        ),
    )
    return Trial(
        source_format="c3d",
        marker_rate_hz=MARKER_HZ,
        marker_labels=("Subject:LANK", "LKNE", "LKNE"),
        marker_descriptions=("", "lateral knee", "medial knee"),
        markers_mm=markers,
        analog_rate_hz=ANALOG_HZ,
        plates=plates,
        events=(FileEvent("left", "foot_contact", 0.05), FileEvent("right", "toe_off", 0.21)),
        subject=SubjectParameters(
            mass_kg=71.5, height_mm=1702.0, leg_length_left_mm=900.0, leg_length_right_mm=905.0
        ),
    )


ORIENTATIONS = {
    "z-up, walking +x": ((0, 0, 1), (1, 0, 0), None),
    "z-up, plate x along -x (walk.c3d)": ((0, 0, 1), (-1, 0, 0), None),
    "z-up, walking +y, second plate at 30°": ((0, 0, 1), (0, 1, 0), (np.cos(0.5), np.sin(0.5), 0)),
    "y-up, walking +x": ((0, 1, 0), (1, 0, 0), None),
    "y-up, walking -z, rotated": ((0, 1, 0), (0.3, 0, -1), None),
}


@pytest.mark.parametrize("up, plate_x, plate_x_2", ORIENTATIONS.values(), ids=ORIENTATIONS.keys())
def test_synthetic_plates_come_back_in_any_orientation(tmp_path, up, plate_x, plate_x_2):
    trial = _trial(up, plate_x, plate_x_2)
    path = tmp_path / "synthetic.c3d"
    write_c3d(trial, path)
    again = read_c3d(path)
    for before, after in zip(trial.plates, again.plates, strict=True):
        assert after.index == before.index
        assert np.allclose(after.corners_mm, before.corners_mm, atol=1e-4)
        assert np.allclose(after.centre_mm, before.centre_mm, atol=1e-4)
        assert np.abs(after.force_N - before.force_N).max() < 1e-3  # float32 channels
        assert np.abs(after.moment_Nmm - before.moment_Nmm).max() < 0.05
        assert np.abs(after.cop_mm - before.cop_mm).max() < 1e-3  # goal: < 0.01 mm
        assert np.abs(after.free_moment_Nmm - before.free_moment_Nmm).max() < 0.1


def test_markers_labels_descriptions_events_subject_come_back(tmp_path):
    trial = _trial((0, 0, 1), (1, 0, 0))
    path = tmp_path / "synthetic.c3d"
    write_c3d(trial, path)
    again = read_trial(path)
    assert again.marker_labels == trial.marker_labels
    assert again.marker_descriptions == trial.marker_descriptions
    assert np.array_equal(np.isnan(again.markers_mm), np.isnan(trial.markers_mm))
    assert np.allclose(
        again.markers_mm, trial.markers_mm.astype(np.float32), atol=0, rtol=0, equal_nan=True
    )  # float32 exactly
    assert (again.marker_rate_hz, again.analog_rate_hz) == (MARKER_HZ, ANALOG_HZ)
    assert [(e.side, e.kind) for e in again.events] == [("left", "foot_contact"), ("right", "toe_off")]
    assert [e.time_s for e in again.events] == pytest.approx([0.05, 0.21], abs=1e-6)
    assert again.subject.mass_kg == pytest.approx(71.5)
    assert again.subject.leg_length_right_mm == 905.0


def test_file_layout_is_nexus_style_type_2(tmp_path):
    import ezc3d

    path = tmp_path / "synthetic.c3d"
    write_c3d(_trial((0, 0, 1), (1, 0, 0)), path)
    params = ezc3d.c3d(str(path))["parameters"]
    plates = params["FORCE_PLATFORM"]
    assert plates["USED"]["value"][0] == 2 and list(plates["TYPE"]["value"]) == [2, 2]
    assert np.asarray(plates["CHANNEL"]["value"]).shape == (6, 2)
    assert np.asarray(plates["CORNERS"]["value"]).shape == (3, 4, 2)
    assert params["ANALOG"]["LABELS"]["value"][:6] == [
        "Force.Fx1",
        "Force.Fy1",
        "Force.Fz1",
        "Moment.Mx1",
        "Moment.My1",
        "Moment.Mz1",
    ]
    assert params["ANALOG"]["UNITS"]["value"][2:4] == ["N", "Nmm"]
    assert list(params["ANALOG"]["SCALE"]["value"]) == [1.0] * 12
    assert params["EVENT"]["CONTEXTS"]["value"] == ["Left", "Right"]
    assert params["EVENT"]["LABELS"]["value"] == ["Foot Strike", "Foot Off"]
    assert params["PROCESSING"]["Bodymass"]["value"][0] == pytest.approx(71.5)


def test_metres_are_read_back_in_mm(tmp_path):
    trial = _trial((0, 1, 0), (1, 0, 0))
    path = tmp_path / "metres.c3d"
    write_c3d(trial, path, length_unit="m")
    again = read_c3d(path)
    assert np.nanmax(np.abs(again.markers_mm - trial.markers_mm)) < 1e-3
    for before, after in zip(trial.plates, again.plates, strict=True):
        assert np.abs(after.cop_mm - before.cop_mm).max() < 1e-3
        assert np.abs(after.moment_Nmm - before.moment_Nmm).max() < 0.05
        assert np.allclose(after.corners_mm, before.corners_mm, atol=1e-3)


@pytest.mark.parametrize(
    "name", ["walk.c3d", "PiG_Motion3_FF.c3d", "PiG_Calibration3_FF.c3d", "PlugInC3D.c3d", "Qualisys.c3d"]
)
def test_real_trials_survive_a_write(tmp_path, name):
    original = read_trial(real_trial_path(name))
    path = tmp_path / "again.c3d"
    write_c3d(original, path)
    again = read_trial(path)
    assert again.marker_labels == original.marker_labels
    assert again.marker_descriptions == original.marker_descriptions
    assert np.allclose(again.markers_mm, original.markers_mm, atol=2e-4, rtol=0, equal_nan=True)
    assert [(e.side, e.kind) for e in again.events] == [(e.side, e.kind) for e in original.events]
    assert np.allclose([e.time_s for e in again.events], [e.time_s for e in original.events], atol=1e-6)
    assert again.subject == original.subject
    for before, after in zip(original.plates, again.plates, strict=True):
        loaded = np.abs(before.force_N[:, 2]) > 20
        assert np.allclose(after.force_N, before.force_N, atol=1e-3)
        assert np.allclose(after.moment_Nmm, before.moment_Nmm, atol=0.02)
        assert np.allclose(after.cop_mm[loaded], before.cop_mm[loaded], atol=1e-3)


def test_rotation_matches_ezc3d_convention():
    corners = np.array([[-232, 1019, 0], [232, 1019, 0], [232, 511, 0], [-232, 511, 0.0]])
    rotation = plate_rotation(corners)  # walk.c3d FP1: x̂ = −x, ẑ = −z (down)
    assert np.allclose(rotation, [[-1, 0, 0], [0, 1, 0], [0, 0, -1]])


def test_bad_plates_are_refused(tmp_path):
    trial = _trial((0, 0, 1), (1, 0, 0))
    no_corners = PlateRecord(**{**trial.plates[0].__dict__, "corners_mm": None})
    with pytest.raises(GaitlabError, match="no corners"):
        write_c3d(Trial(**{**trial.__dict__, "plates": (no_corners,)}), tmp_path / "a.c3d")
    with pytest.raises(GaitlabError, match="whole multiple"):
        write_c3d(Trial(**{**trial.__dict__, "analog_rate_hz": 250.0}), tmp_path / "b.c3d")
    short = PlateRecord(**{**trial.plates[0].__dict__, "force_N": trial.plates[0].force_N[:10]})
    with pytest.raises(GaitlabError, match="samples"):
        write_c3d(Trial(**{**trial.__dict__, "plates": (short,)}), tmp_path / "c.c3d")
    flat = PlateRecord(**{**trial.plates[0].__dict__, "corners_mm": np.zeros((4, 3))})
    with pytest.raises(GaitlabError, match="do not span"):
        write_c3d(Trial(**{**trial.__dict__, "plates": (flat,)}), tmp_path / "d.c3d")


def test_plate_type_ezc3d_cannot_extract_is_skipped_with_a_reason(tmp_path):
    import ezc3d

    path = tmp_path / "synthetic.c3d"
    write_c3d(_trial((0, 0, 1), (1, 0, 0)), path)
    c3d = ezc3d.c3d(str(path))
    c3d["parameters"]["FORCE_PLATFORM"]["TYPE"]["value"] = np.array([2, 5])
    c3d.write(str(tmp_path / "type5.c3d"))
    trial = read_trial(tmp_path / "type5.c3d")
    assert trial.plates == ()
    assert any("force plates skipped" in w and "Type 5" in w for w in trial.warnings)
    assert trial.markers_mm.shape == (N_FRAMES, 3, 3)


def test_any_plate_orientation_round_trips(tmp_path_factory):
    """Property: for a plate in any orientation, COP < 1e-3 mm and force < 1e-3 N after write/read."""
    from hypothesis import given, settings
    from hypothesis import strategies as st

    unit = st.floats(-1, 1)

    @settings(max_examples=15, deadline=None)
    @given(
        st.tuples(unit, unit, unit, unit).filter(lambda q: np.linalg.norm(q) > 0.1),
        st.tuples(*[st.floats(-3000, 3000)] * 3),
    )
    def check(quaternion, centre):
        w, x, y, z = np.array(quaternion) / np.linalg.norm(quaternion)
        rotation = np.array(
            [
                [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
            ]
        )
        base = _trial((0, 0, 1), (1, 0, 0))
        plate = _plate(1, rotation, np.array(centre), len(base.plates[0].force_N))
        trial = Trial(**{**base.__dict__, "plates": (plate,)})
        path = tmp_path_factory.mktemp("orientation") / "p.c3d"
        write_c3d(trial, path)
        (after,) = read_c3d(path).plates
        assert np.abs(after.force_N - plate.force_N).max() < 1e-3
        assert np.abs(after.cop_mm - plate.cop_mm).max() < 1e-3
        assert np.abs(after.free_moment_Nmm - plate.free_moment_Nmm).max() < 0.2

    check()


def test_more_than_255_markers_use_labels2(tmp_path):
    n_markers = 300
    markers = np.arange(N_FRAMES * n_markers * 3, dtype=float).reshape(N_FRAMES, n_markers, 3) + 1
    trial = Trial(
        source_format="c3d",
        marker_rate_hz=MARKER_HZ,
        marker_labels=tuple(f"M{k}" for k in range(n_markers)),
        marker_descriptions=tuple(f"marker {k}" for k in range(n_markers)),
        markers_mm=markers,
        analog_rate_hz=None,
    )
    write_c3d(trial, tmp_path / "many.c3d")
    again = read_trial(tmp_path / "many.c3d")
    assert again.marker_labels == trial.marker_labels
    assert again.marker_descriptions == trial.marker_descriptions
    assert np.array_equal(again.markers_mm, markers)
    assert again.analog_rate_hz is None and again.plates == ()
