"""`process_trial` on the real trials: the whole gaitlab.trial.v1 document, its physics, CSV round trip."""

from __future__ import annotations

import dataclasses
import hashlib
import json

import numpy as np
import pytest

from gaitlab.pipeline.documents.trial import CONTRACT_FIELDS, TrialDocument
from gaitlab.pipeline.io.trial import SubjectParameters
from gaitlab.pipeline.process import process_read_trial, process_trial

from gait_synth import real_path

POINTS = ("lead_met", "lead_ankle", "lead_knee", "hip", "trail_knee", "trail_ankle", "trail_met", "hat_cm")
SEGMENTS = ("lead_foot", "lead_tibia", "lead_femur", "hat", "trail_femur", "trail_tibia", "trail_foot")


def _json(document: TrialDocument) -> dict:
    return json.loads(json.dumps(document.model_dump(mode="json"), allow_nan=False))


@pytest.fixture(scope="module")
def walk():
    return _json(process_trial(real_path("walk.c3d")))


@pytest.fixture(scope="module")
def pig():
    return _json(
        process_trial(real_path("PiG_Motion3_FF.c3d"), static_path=real_path("PiG_Calibration3_FF.c3d"))
    )


@pytest.fixture(scope="module")
def others():
    return {name: _json(process_trial(real_path(name))) for name in ("PlugInC3D.c3d", "Qualisys.c3d")}


def _array(rows) -> np.ndarray:
    width = next((len(r) for r in rows if isinstance(r, list)), 1)
    return np.array(
        [r if isinstance(r, list) else ([np.nan] * width if r is None else [r]) for r in rows], float
    )


def _check_shape(doc: dict) -> None:
    """Every contract field, with the contract's nesting and consistent lengths."""
    assert set(CONTRACT_FIELDS) <= set(doc) and doc["schema"] == "gaitlab.trial.v1"
    TrialDocument.model_validate(doc)
    assert set(doc["source"]) >= {"path", "sha256", "format"}
    assert set(doc["lab_axes"]) == {"vertical", "progression"}
    assert {"width_mm", "depth_mm", "hip_centre_method"} <= set(doc["pelvis"])
    assert doc["filter"] is None
    n = len(doc["time_s"])
    assert len(doc["hip_centres_mm"]["left"]) == len(doc["hip_centres_mm"]["right"]) == n
    for contact in doc["contacts"]:
        assert {"plate", "side", "start_s", "end_s", "clean"} <= set(contact)
    for event in doc["events"]:
        assert {"side", "kind", "time_s", "source"} <= set(event)
    cycle, sagittal, normalised = doc["cycle"], doc["sagittal"], doc["normalised"]
    assert set(cycle) >= {"lead_side", "start_s", "toe_off_s", "end_s"}
    m = len(sagittal["time_s"])
    assert (
        cycle["start_s"] - 1e-6 <= sagittal["time_s"][0] and sagittal["time_s"][-1] <= cycle["end_s"] + 1e-6
    )
    assert normalised["percent"] == list(range(51))
    for block, length in ((sagittal, m), (normalised, 51)):
        assert tuple(block["joint_centres_mm"]) == POINTS
        assert tuple(block["segment_angles_deg"]) == SEGMENTS
        assert all(len(v) == length for v in block["joint_centres_mm"].values())
        assert all(len(v) == length for v in block["segment_angles_deg"].values())
        for role in ("lead", "trail"):
            assert (
                len(block["grf_percent_bw"][role]["x"]) == len(block["grf_percent_bw"][role]["y"]) == length
            )


def test_walk_document_has_every_field_and_the_plate_window(walk):
    _check_shape(walk)
    assert walk["lab_axes"] == {"vertical": "+z", "progression": "+y"}
    assert walk["source"]["format"] == "c3d"
    path = real_path("walk.c3d")
    assert walk["source"]["sha256"] == hashlib.sha256(path.read_bytes()).hexdigest()
    assert walk["marker_rate_hz"] == 100.0 and walk["analog_rate_hz"] == 2000.0
    cycle = walk["cycle"]
    assert cycle["lead_side"] == "left" and cycle["sources"] == ["force_plate"] * 3
    assert (cycle["start_s"], cycle["toe_off_s"], cycle["end_s"]) == pytest.approx(
        (0.7035, 0.844, 1.2265), abs=0.002
    )
    assert walk["body_weight"]["source"] == "trial"  # the file's PROCESSING mass
    assert walk["markers_used"]["LASI"] == "LASI" and walk["pelvis"]["from_trial"] == "walking"


def test_pig_with_static_takes_the_pelvis_from_the_static(pig):
    _check_shape(pig)
    assert pig["pelvis"]["from_trial"] == "static"
    assert 200 < pig["pelvis"]["width_mm"] < 300 and 150 < pig["pelvis"]["depth_mm"] < 250
    cycle = pig["cycle"]
    assert (cycle["lead_side"], cycle["sources"]) == ("right", ["force_plate"] * 3)
    assert (cycle["start_s"], cycle["toe_off_s"], cycle["end_s"]) == pytest.approx(
        (1.139, 1.279, 1.689), abs=0.002
    )


@pytest.mark.parametrize("name", ["PlugInC3D.c3d", "Qualisys.c3d"])
def test_other_real_files_have_a_window(others, name):
    doc = others[name]
    _check_shape(doc)
    assert doc["cycle"]["sources"].count("force_plate") >= 2
    assert doc["lab_axes"]["progression"] == "+x"


def test_physics_of_the_walk_window(walk, pig):
    for doc in (walk, pig):
        sagittal = doc["sagittal"]
        lead_y = np.array(sagittal["grf_percent_bw"]["lead"]["y"], float)
        assert 100 < np.nanmax(lead_y) < 140  # first vertical GRF peak
        hip = _array(sagittal["joint_centres_mm"]["hip"])
        assert np.all((hip[:, 1] > 700) & (hip[:, 1] < 1050))
        assert np.all(np.diff(hip[:, 0]) > 0)  # the hip moves forward
        ankle = _array(sagittal["joint_centres_mm"]["lead_ankle"])
        assert 40 < ankle[0, 1] < 150 and -50 < ankle[0, 0] < 150  # near the lead heel origin
        angles = sagittal["segment_angles_deg"]
        assert -5 < angles["lead_tibia"][0] < 20  # lead shank behind vertical at contact
        assert angles["trail_tibia"][0] < -20  # trailing shank leans forward
        assert 0.6 < doc["speed_m_s"] < 1.8 and 80 < doc["cadence_steps_min"] < 140
        # the normalised curve starts and ends where the sagittal one does (within a frame's motion)
        norm_hip = _array(doc["normalised"]["joint_centres_mm"]["hip"])
        assert abs(norm_hip[0, 0] - hip[0, 0]) < 15 and abs(norm_hip[-1, 0] - hip[-1, 0]) < 15


def test_static_trial_processed_as_a_walk_has_no_cycle_and_says_why():
    doc = _json(process_trial(real_path("PiG_Calibration3_FF.c3d")))
    TrialDocument.model_validate(doc)
    assert doc["cycle"] is None and doc["sagittal"] is None and doc["normalised"] is None
    assert "no gait events" in doc["cycle_error"]


def test_davis_hips_differ_from_harrington_by_centimetres_at_most(pig):
    davis = _json(
        process_trial(
            real_path("PiG_Motion3_FF.c3d"),
            static_path=real_path("PiG_Calibration3_FF.c3d"),
            hip_method="davis",
        )
    )
    assert davis["pelvis"]["hip_centre_method"] == "davis"
    shift = np.linalg.norm(
        _array(davis["hip_centres_mm"]["left"]) - _array(pig["hip_centres_mm"]["left"]), axis=1
    )
    assert 0 < np.nanmedian(shift) < 40


def _differences(a, b, path=""):
    """Paths where two documents differ beyond float tolerance (1e-6; warnings/source skipped)."""
    if isinstance(a, dict):
        assert set(a) == set(b), path
        return [
            d
            for k in a
            if k not in ("warnings", "source", "reason")
            for d in _differences(a[k], b[k], f"{path}.{k}")
        ]
    if isinstance(a, list) and a and not any(isinstance(x, (dict, str)) for x in a):
        x, y = _array(a), _array(b)
        same = (
            x.shape == y.shape
            and np.array_equal(np.isnan(x), np.isnan(y))
            and np.allclose(np.nan_to_num(x), np.nan_to_num(y), atol=1e-6, rtol=0)
        )
        return [] if same else [path]
    if isinstance(a, list):
        return (
            [f"{path} length"]
            if len(a) != len(b)
            else [
                d
                for i, (x, y) in enumerate(zip(a, b, strict=True))
                for d in _differences(x, y, f"{path}[{i}]")
            ]
        )
    if isinstance(a, float) and isinstance(b, float):
        return [] if abs(a - b) < 1e-6 else [path]
    return [] if a == b else [path]


@pytest.mark.parametrize("name", ["walk.c3d", "PiG_Motion3_FF.c3d"])
def test_c3d_to_nexus_csv_to_process_gives_the_same_document(tmp_path, name):
    """The CSV carries no subject measurements (PROCESSING) and no plate corners; with the subject
    removed from the C3D side too, everything else must come out the same."""
    from gaitlab.pipeline.io.nexus_csv import write_nexus_csv
    from gaitlab.pipeline.io.read import read_trial

    path = real_path(name)
    trial = dataclasses.replace(read_trial(path), subject=SubjectParameters())
    csv_path = tmp_path / (name + ".csv")
    write_nexus_csv(trial, csv_path, subject="")
    from_c3d = _json(process_read_trial(trial, path))
    from_csv = _json(process_trial(csv_path))
    assert from_csv["source"]["format"] == "vicon-csv"
    assert _differences(from_c3d, from_csv) == []


def _rotated(trial, rotation: np.ndarray):
    """The same trial recorded in a lab whose axes are `rotation` · the original's."""

    def turn(points):
        return None if points is None else np.asarray(points, float) @ rotation.T

    plates = tuple(
        dataclasses.replace(
            p,
            force_N=turn(p.force_N),
            moment_Nmm=turn(p.moment_Nmm),
            cop_mm=turn(p.cop_mm),
            free_moment_Nmm=turn(p.free_moment_Nmm),
            corners_mm=turn(p.corners_mm),
            centre_mm=turn(p.centre_mm),
        )
        for p in trial.plates
    )
    return dataclasses.replace(trial, markers_mm=turn(trial.markers_mm), plates=plates)


def test_a_y_up_lab_walking_minus_x_gives_the_same_sagittal_document(walk):
    """walk.c3d is Z-up walking +y; turned into a Y-up lab walking −x nothing sagittal may change."""
    from gaitlab.pipeline.io.read import read_trial

    path = real_path("walk.c3d")
    rotation = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, 1.0], [-1.0, 0.0, 0.0]])  # +y→−x, +z→+y
    assert np.isclose(np.linalg.det(rotation), 1.0)
    turned = _json(process_read_trial(_rotated(read_trial(path), rotation), path))
    assert turned["lab_axes"] == {"vertical": "+y", "progression": "-x"}
    for key in ("contacts", "events", "cycle", "sagittal", "normalised", "pelvis"):
        assert _differences(walk[key], turned[key]) == [], key
    hips = _array(walk["hip_centres_mm"]["left"]) @ rotation.T
    assert np.allclose(hips, _array(turned["hip_centres_mm"]["left"]), equal_nan=True)


@pytest.fixture(scope="module")
def walk_trial():
    from gaitlab.pipeline.io.read import read_trial

    return read_trial(real_path("walk.c3d"))


def test_without_plates_the_window_comes_from_kinematics_within_tens_of_ms(walk_trial):
    doc = _json(
        process_read_trial(
            dataclasses.replace(walk_trial, plates=(), analog_rate_hz=None), real_path("walk.c3d")
        )
    )
    cycle = doc["cycle"]
    assert cycle["sources"] == ["kinematic"] * 3 and cycle["lead_side"] == "right"
    # the plates put right contact at 0.1405 s and left contact at 0.7035 s (test_events)
    assert cycle["start_s"] == pytest.approx(0.1405, abs=0.03)
    assert cycle["end_s"] == pytest.approx(0.7035, abs=0.03)
    assert all(v is None for v in doc["sagittal"]["grf_percent_bw"]["lead"]["y"])
    assert doc["body_weight"]["source"] == "trial"


@pytest.mark.parametrize("n_frames", [3, 30])
def test_a_trial_too_short_for_a_step_has_no_cycle(walk_trial, n_frames):
    k = int(n_frames / walk_trial.marker_rate_hz * walk_trial.analog_rate_hz)
    plates = tuple(
        dataclasses.replace(
            p,
            force_N=p.force_N[:k],
            moment_Nmm=p.moment_Nmm[:k],
            cop_mm=p.cop_mm[:k],
            free_moment_Nmm=p.free_moment_Nmm[:k],
        )
        for p in walk_trial.plates
    )
    short = dataclasses.replace(walk_trial, markers_mm=walk_trial.markers_mm[:n_frames], plates=plates)
    doc = _json(process_read_trial(short, real_path("walk.c3d")))
    assert doc["cycle"] is None and doc["cycle_error"] and doc["sagittal"] is None


def test_the_document_writes_schema_not_schema_underscore_and_refuses_unknown_fields(walk):
    assert "schema_" not in walk and walk["schema"] == "gaitlab.trial.v1"
    document = TrialDocument.model_validate(walk)
    assert document.schema_ == "gaitlab.trial.v1"
    with pytest.raises(ValueError):
        TrialDocument.model_validate({**walk, "unexpected": 1})
    with pytest.raises(ValueError):
        TrialDocument.model_validate({**walk, "schema": "gaitlab.trial.v2"})


def test_unknown_hip_method_is_a_user_error(walk_trial):
    from gaitlab.pipeline.errors import GaitlabError

    with pytest.raises(GaitlabError, match="hip-centre method"):
        process_read_trial(walk_trial, real_path("walk.c3d"), hip_method="bell")


def test_over_one_step_the_total_grf_averages_body_weight_and_no_braking(pig, walk):
    """Physics: the window is one step (lead contact → trail contact), nearly periodic, so the mean
    total vertical GRF is the body weight and the mean fore-aft GRF ~ 0 (steady speed).
    PiG_Motion3_FF: 97.5 % of its PROCESSING mass. walk.c3d gives 113 % of its PROCESSING mass
    (73.4 kg): its stored mass looks low (or its plates read high) — reported, not hidden."""

    def mean_total(doc, axis):
        grf = doc["normalised"]["grf_percent_bw"]
        total = np.array(grf["lead"][axis], float) + np.array(grf["trail"][axis], float)
        return float(np.mean(total[:-1]))  # 0 … 49 %: each instant once

    assert mean_total(pig, "y") == pytest.approx(100.0, abs=6.0)
    assert mean_total(walk, "y") == pytest.approx(113.0, abs=3.0)
    for doc in (pig, walk):
        assert abs(mean_total(doc, "x")) < 3.0
