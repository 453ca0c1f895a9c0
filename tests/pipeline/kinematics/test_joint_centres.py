"""Knee/ankle/foot points (gaitlab.pipeline.kinematics.joint_centres, thesis §6.3.7)."""

from __future__ import annotations

import numpy as np
import pytest

from gaitlab.pipeline.gait.axes import LabAxes
from gaitlab.pipeline.kinematics.hip_centres import HipCentres, hip_centres_mm
from gaitlab.pipeline.kinematics.joint_centres import NO_MEDIAL_INFO, joint_centres_mm, medio_lateral_unit
from gaitlab.pipeline.kinematics.markers import MarkerSet, resolve_markers
from gaitlab.pipeline.kinematics.pelvis import facing_axes, pelvis_dimensions
from tests.conftest import real_trial_path, shared_path

from kin_helpers import read_real

AXES = LabAxes(vertical="+z", progression="+x")  # left = +y


def _legs(with_medial: bool, with_mt1: bool) -> MarkerSet:
    points = {}
    for s, sign in (("L", 1.0), ("R", -1.0)):
        points[s + "KNE"] = [[100.0, sign * 140.0, 500.0]]
        points[s + "ANK"] = [[80.0, sign * 120.0, 80.0]]
        points[s + "HEE"] = [[20.0, sign * 100.0, 30.0]]
        points[s + "TOE"] = [[250.0, sign * 100.0, 25.0]]
        if with_medial:
            points[s + "KNM"] = [[104.0, sign * 40.0, 496.0]]
            points[s + "MED"] = [[84.0, sign * 50.0, 70.0]]
        if with_mt1:
            points[s + "MT1"] = [[220.0, sign * 70.0, 20.0]]
    arrays = {k: np.asarray(v, float) for k, v in points.items()}
    return MarkerSet(labels={k: k for k in arrays}, positions_mm=arrays)


HIPS = HipCentres(left=np.array([[120.0, 90.0, 900.0]]), right=np.array([[120.0, -90.0, 900.0]]))


def test_midpoint_of_lateral_and_medial_markers():
    centres = joint_centres_mm(_legs(True, True), HIPS, AXES)
    left = centres.by_side["left"]
    np.testing.assert_allclose(left["knee"][0], [102.0, 90.0, 498.0])
    np.testing.assert_allclose(left["ankle"][0], [82.0, 85.0, 75.0])
    np.testing.assert_allclose(left["met"][0], [220.0, 70.0, 20.0])  # MT1 when present
    np.testing.assert_allclose(left["toe"][0], [250.0, 100.0, 25.0])
    assert centres.warnings == ()


def test_lateral_marker_projected_into_leg_plane_without_medial():
    centres = joint_centres_mm(_legs(False, False), HIPS, AXES)
    right = centres.by_side["right"]
    # sagittal (x, z) kept from the lateral marker, medio-lateral moved to the hip's (−90)
    np.testing.assert_allclose(right["knee"][0], [100.0, -90.0, 500.0])
    np.testing.assert_allclose(right["ankle"][0], [80.0, -90.0, 80.0])
    np.testing.assert_allclose(right["met"][0], [250.0, -100.0, 25.0])  # TOE when no MT1
    # a marker set with no medial marker at all: one info line, not four warnings
    assert centres.warnings == (NO_MEDIAL_INFO,) and "projected" in NO_MEDIAL_INFO


def test_a_set_with_some_medial_markers_warns_per_joint_that_lacks_one():
    markers = _legs(True, False)
    del markers.positions_mm["RMED"], markers.labels["RMED"]
    centres = joint_centres_mm(markers, HIPS, AXES)
    assert len(centres.warnings) == 1 and centres.warnings[0].startswith("RANK: no medial marker")


def test_medio_lateral_unit_points_left():
    np.testing.assert_allclose(medio_lateral_unit(AXES), [0, 1, 0])
    np.testing.assert_allclose(medio_lateral_unit(LabAxes("+y", "+x")), [0, 0, -1])


def test_medial_gap_falls_back_frame_by_frame():
    legs = _legs(True, False)
    positions = {k: np.repeat(v, 2, axis=0) for k, v in legs.positions_mm.items()}
    positions["LKNM"][1] = np.nan
    centres = joint_centres_mm(
        MarkerSet(legs.labels, positions),
        HipCentres(np.repeat(HIPS.left, 2, 0), np.repeat(HIPS.right, 2, 0)),
        AXES,
    )
    knee = centres.by_side["left"]["knee"]
    np.testing.assert_allclose(knee[0], [102.0, 90.0, 498.0])
    np.testing.assert_allclose(knee[1], [100.0, 90.0, 500.0])
    assert any("1 frame" in w for w in centres.warnings)


def test_qualisys_uses_medial_markers_and_mt1():
    markers = resolve_markers(read_real(str(shared_path("data", "real", "Qualisys.c3d"))))
    hips = hip_centres_mm(markers, pelvis_dimensions(markers))
    axes = LabAxes(vertical="+z", progression="+x")
    centres = joint_centres_mm(markers, hips, axes)
    assert not [w for w in centres.warnings if "KNE" in w or "ANK" in w]
    np.testing.assert_allclose(centres.by_side["left"]["met"], markers.positions_mm["LMT1"])
    femur = np.linalg.norm(centres.by_side["left"]["hip"] - centres.by_side["left"]["knee"], axis=1)
    assert 330 < np.nanmedian(femur) < 500


def test_plug_in_gait_segment_lengths_are_human():
    trial = read_real(str(real_trial_path("PiG_Calibration3_FF.c3d")))  # 1760 mm subject
    markers = resolve_markers(trial)
    axes = facing_axes(markers, "+z")  # standing: faces +x (walks along +y later)
    centres = joint_centres_mm(markers, hip_centres_mm(markers, pelvis_dimensions(markers)), axes)
    for side in ("left", "right"):
        points = centres.by_side[side]
        femur = np.nanmedian(np.linalg.norm(points["hip"] - points["knee"], axis=1))
        tibia = np.nanmedian(np.linalg.norm(points["knee"] - points["ankle"], axis=1))
        assert 0.245 * 1760 * 0.85 < femur < 0.245 * 1760 * 1.15
        assert 0.246 * 1760 * 0.85 < tibia < 0.246 * 1760 * 1.15
        # the projection keeps the lateral marker's sagittal coordinates and takes the hip's ML
        lateral = markers.positions_mm[("L" if side == "left" else "R") + "KNE"]
        np.testing.assert_allclose(axes.to_sagittal(points["knee"]), axes.to_sagittal(lateral))
    assert centres.warnings == (NO_MEDIAL_INFO,)


@pytest.mark.parametrize("side", ["left", "right"])
def test_every_point_has_trial_shape(side):
    centres = joint_centres_mm(_legs(True, True), HIPS, AXES)
    assert set(centres.by_side[side]) == {"hip", "knee", "ankle", "met", "heel", "toe"}
    assert all(v.shape == (1, 3) for v in centres.by_side[side].values())
