"""Sagittal frame, floor, segment angles (gaitlab.pipeline.kinematics.sagittal; contracts.md conventions)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.gait.axes import LabAxes
from gaitlab.pipeline.io.trial import PlateRecord, Trial
from gaitlab.pipeline.kinematics.joint_centres import JointCentres
from gaitlab.pipeline.kinematics.markers import MarkerSet
from gaitlab.pipeline.kinematics.sagittal import (
    JOINT_CENTRE_NAMES,
    SEGMENTS,
    floor_height_mm,
    sagittal_joint_centres,
    sagittal_origin_x_mm,
    segment_angle_deg,
    segment_angles_deg,
    to_sagittal_mm,
)


def test_shank_leaning_forward_is_negative():
    ankle, knee = np.array([[0.0, 80.0]]), np.array([[100.0, 480.0]])  # knee ahead of ankle
    angle = segment_angle_deg(ankle, knee)[0]
    assert angle < 0 and angle == pytest.approx(-np.degrees(np.arctan(100 / 400)))


@pytest.mark.parametrize(
    "dx, dy, expected",
    [(0, 1, 0.0), (-1, 1, 45.0), (1, 1, -45.0), (-1, 0, 90.0), (1, 0, -90.0), (0, -1, 180.0)],
)
def test_angle_table(dx, dy, expected):
    angle = segment_angle_deg(np.array([[5.0, 5.0]]), np.array([[5.0 + dx, 5.0 + dy]]))[0]
    assert (abs(angle) if expected == 180.0 else angle) == pytest.approx(expected)  # ±180 both upside down


@settings(max_examples=50, deadline=None)
@given(st.floats(-170, 170), st.floats(10, 1000))
def test_angle_inverts_the_segment_axis(theta_deg, length):
    """The chain's axis u(θ) = (−sin θ, cos θ) (chain_model docstring) gives back θ."""
    theta = np.radians(theta_deg)
    proximal = np.array([[-length * np.sin(theta), length * np.cos(theta)]])
    assert segment_angle_deg(np.zeros((1, 2)), proximal)[0] == pytest.approx(theta_deg, abs=1e-9)


@pytest.mark.parametrize(
    "vertical, progression, point, expected",
    [
        ("+z", "+x", [1, 2, 3], [1, 3]),
        ("+z", "-x", [1, 2, 3], [-1, 3]),
        ("+y", "+z", [1, 2, 3], [3, 2]),
        ("-z", "-y", [1, 2, 3], [-2, -3]),
    ],
)
def test_to_sagittal_shifts_origin_and_floor(vertical, progression, point, expected):
    xy = to_sagittal_mm(np.array([point], float), LabAxes(vertical, progression), 10.0, -5.0)
    np.testing.assert_allclose(xy[0], np.array(expected) - [10.0, -5.0])


def _plate(corners):
    zeros = np.zeros((2, 3))
    return PlateRecord(
        index=1,
        force_N=zeros,
        moment_Nmm=zeros,
        cop_mm=zeros,
        free_moment_Nmm=zeros,
        corners_mm=None if corners is None else np.asarray(corners, float),
        centre_mm=None,
    )


def _trial(plates):
    return Trial(
        source_format="c3d",
        marker_rate_hz=100.0,
        marker_labels=(),
        marker_descriptions=(),
        markers_mm=np.zeros((2, 0, 3)),
        analog_rate_hz=1000.0,
        plates=tuple(plates),
    )


def test_floor_from_plate_corners():
    corners = [[0, 0, 12], [500, 0, 12], [500, 400, 12], [0, 400, 12]]
    level = floor_height_mm(_trial([_plate(corners)]), LabAxes("+z", "+x"))
    assert level.height_mm == pytest.approx(12.0) and level.source == "force_plate_corners"
    assert floor_height_mm(_trial([_plate(corners)]), LabAxes("-z", "+x")).height_mm == pytest.approx(-12.0)


def test_floor_from_lowest_foot_marker_without_corners():
    heel = np.column_stack([np.arange(200.0), np.zeros(200), np.linspace(40, 30, 200)])
    heel[5, 2] = -500.0  # one stray sample is ignored
    markers = MarkerSet({"LHEE": "LHEE"}, {"LHEE": heel})
    level = floor_height_mm(_trial([_plate(None)]), LabAxes("+z", "+x"), markers)
    assert level.source == "lowest_foot_marker"
    assert level.height_mm == pytest.approx(30.0 - 7.0, abs=0.2)
    with pytest.raises(GaitlabError, match="cannot find the floor"):
        floor_height_mm(_trial([]), LabAxes("+z", "+x"), MarkerSet({}, {}))


def test_origin_uses_nearest_seen_frame():
    heel = np.array([[np.nan] * 3, [np.nan] * 3, [120.0, 0, 30], [150.0, 0, 30]])
    assert sagittal_origin_x_mm(heel, LabAxes("+z", "-x"), 0) == pytest.approx(-120.0)
    with pytest.raises(GaitlabError, match="never seen"):
        sagittal_origin_x_mm(np.full((3, 3), np.nan), LabAxes("+z", "+x"), 0)


def _centres():
    def leg(dx):
        return {
            "hip": np.array([[dx, 0, 900.0]]),
            "knee": np.array([[dx + 50, 0, 480.0]]),
            "ankle": np.array([[dx, 0, 80.0]]),
            "met": np.array([[dx + 140, 0, 20.0]]),
            "heel": np.array([[dx - 60, 0, 25.0]]),
            "toe": np.array([[dx + 170, 0, 20.0]]),
        }

    return JointCentres(by_side={"left": leg(0.0), "right": leg(300.0)})


def test_sagittal_joint_centres_and_segments():
    points = sagittal_joint_centres(
        _centres(), "right", LabAxes("+z", "+x"), origin_x_mm=240.0, floor_mm=0.0, hat_above_hip_mm=300.0
    )
    assert tuple(points) == JOINT_CENTRE_NAMES
    np.testing.assert_allclose(points["lead_ankle"][0], [60.0, 80.0])
    np.testing.assert_allclose(points["hip"][0], [-90.0, 900.0])  # mean of the two hips
    np.testing.assert_allclose(points["hat_cm"][0], [-90.0, 1200.0])
    angles = segment_angles_deg(points)
    assert (
        set(angles)
        == set(SEGMENTS)
        == {"lead_foot", "lead_tibia", "lead_femur", "hat", "trail_femur", "trail_tibia", "trail_foot"}
    )
    assert angles["hat"][0] == pytest.approx(0.0)
    assert angles["lead_tibia"][0] < 0  # knee ahead of the ankle
    with pytest.raises(GaitlabError, match="lead side"):
        sagittal_joint_centres(_centres(), "middle", LabAxes("+z", "+x"), 0.0, 0.0, 0.0)


@pytest.mark.parametrize("name", ["PiG_Motion3_FF.c3d", "walk.c3d"])
def test_real_gait_signs_at_the_files_own_events(name):
    """Physics on real walking: at a foot contact that leg reaches forward (tibia and femur > 0,
    ankle ahead of knee ahead of hip); at toe-off the shank leans forward (tibia < 0)."""
    from gaitlab.pipeline.kinematics.hip_centres import hip_centres_mm
    from gaitlab.pipeline.kinematics.joint_centres import joint_centres_mm
    from gaitlab.pipeline.kinematics.markers import resolve_markers
    from gaitlab.pipeline.kinematics.pelvis import pelvis_dimensions
    from tests.conftest import real_trial_path

    from kin_helpers import read_real

    trial = read_real(str(real_trial_path(name)))
    axes = LabAxes("+z", "+y")  # both files: z up, walking along +y (checked by eye)
    markers = resolve_markers(trial)
    centres = joint_centres_mm(markers, hip_centres_mm(markers, pelvis_dimensions(markers)), axes)
    checked = 0
    for event in trial.events:
        frame = int(round(event.time_s * trial.marker_rate_hz))
        leg = {k: axes.to_sagittal(v[frame : frame + 1]) for k, v in centres.by_side[event.side].items()}
        tibia, femur = (
            segment_angle_deg(leg["ankle"], leg["knee"])[0],
            segment_angle_deg(leg["knee"], leg["hip"])[0],
        )
        if not np.isfinite([tibia, femur]).all():
            continue
        if event.kind == "foot_contact":
            assert tibia > 0 and femur > 10, (event, tibia, femur)
        else:
            assert tibia < -20, (event, tibia)
        checked += 1
    assert checked >= 6
