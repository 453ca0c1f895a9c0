"""Pelvis frame and dimensions (gaitlab.pipeline.kinematics.pelvis, thesis Eqs 6.1–6.6)."""

from __future__ import annotations

import numpy as np
import pytest

from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.gait.axes import LabAxes
from gaitlab.pipeline.kinematics.markers import MarkerSet, resolve_markers
from gaitlab.pipeline.kinematics.pelvis import (
    facing_axes,
    pelvis_dimensions,
    pelvis_frame,
    posterior_pelvis_mm,
)
from tests.conftest import real_trial_path

from kin_helpers import read_real, trial_from_points


def _pelvis_set(lasi, rasi, posterior: dict) -> MarkerSet:
    positions = {"LASI": np.atleast_2d(lasi).astype(float), "RASI": np.atleast_2d(rasi).astype(float)}
    positions.update({k: np.atleast_2d(v).astype(float) for k, v in posterior.items()})
    return MarkerSet(labels={k: k for k in positions}, positions_mm=positions)


def test_dimensions_of_a_box_pelvis():
    # ASIS 250 mm apart at x = 0; PSIS 80 mm apart, 160 mm behind: PW 250, PD 160
    markers = _pelvis_set([0, 125, 900], [0, -125, 900], {"LPSI": [-160, 40, 900], "RPSI": [-160, -40, 900]})
    dims = pelvis_dimensions(markers)
    assert dims.width_mm == pytest.approx(250.0) and dims.depth_mm == pytest.approx(160.0)


def test_sacrum_replaces_mid_psis():
    markers = _pelvis_set([0, 125, 900], [0, -125, 900], {"SACR": [-150, 0, 920]})
    assert pelvis_dimensions(markers).depth_mm == pytest.approx(np.hypot(150, 20))
    np.testing.assert_allclose(posterior_pelvis_mm(markers), [[-150, 0, 920]])


def test_frame_is_right_handed_isb():
    # lab: x forward, y left, z up; pelvis tilted: PSIS higher than ASIS
    markers = _pelvis_set([0, 125, 900], [0, -125, 900], {"LPSI": [-160, 40, 950], "RPSI": [-160, -40, 950]})
    rotation = pelvis_frame(markers).rotation[0]
    np.testing.assert_allclose(rotation.T @ rotation, np.eye(3), atol=1e-12)
    assert np.linalg.det(rotation) == pytest.approx(1.0)
    x, y, z = rotation.T
    np.testing.assert_allclose(z, [0, -1, 0], atol=1e-12)  # to the right
    assert x[0] > 0.9 and x[2] < 0 and y[2] > 0.9  # anterior (tilted down), superior


def test_median_over_frames_ignores_gaps():
    lasi = np.array([[0, 125, 900], [np.nan] * 3, [0, 125, 900]])
    markers = _pelvis_set(lasi, np.tile([0, -125, 900], (3, 1)), {"SACR": np.tile([-160, 0, 900], (3, 1))})
    assert pelvis_dimensions(markers).width_mm == pytest.approx(250.0)
    assert np.isnan(pelvis_frame(markers).origin_mm[1]).all()


def test_no_common_frame_is_an_error():
    markers = _pelvis_set(
        [[0, 125, 900], [np.nan] * 3],
        [[np.nan] * 3, [0, -125, 900]],
        {"SACR": [[-160, 0, 900], [-160, 0, 900]]},
    )
    with pytest.raises(GaitlabError, match="no frame shows"):
        pelvis_dimensions(markers)


def test_metres_instead_of_mm_is_caught():
    markers = _pelvis_set([0, 0.125, 0.9], [0, -0.125, 0.9], {"SACR": [-0.16, 0, 0.9]})
    with pytest.raises(GaitlabError, match="not a human pelvis"):
        pelvis_dimensions(markers)


def test_missing_posterior_markers_is_an_error():
    with pytest.raises(GaitlabError, match="SACR"):
        posterior_pelvis_mm(_pelvis_set([0, 125, 900], [0, -125, 900], {}))


@pytest.mark.parametrize(
    "name", ["PiG_Motion3_FF.c3d", "PiG_Calibration3_FF.c3d", "PlugInC3D.c3d", "walk.c3d"]
)
def test_real_pelvis_dimensions_are_human(name):
    dims = pelvis_dimensions(resolve_markers(read_real(str(real_trial_path(name)))))
    assert 200 < dims.width_mm < 300 and 150 < dims.depth_mm < 250


def test_static_and_walking_trial_agree():
    walk = pelvis_dimensions(resolve_markers(read_real(str(real_trial_path("PiG_Motion3_FF.c3d")))))
    static = pelvis_dimensions(resolve_markers(read_real(str(real_trial_path("PiG_Calibration3_FF.c3d")))))
    assert abs(walk.width_mm - static.width_mm) < 3 and abs(walk.depth_mm - static.depth_mm) < 3


def test_trial_helper_roundtrip():
    trial = trial_from_points({"LASI": [0, 125, 900]})
    assert trial.markers_mm.shape == (1, 1, 3)


def test_facing_axes_from_the_pelvis():
    # ASIS at x = 0, PSIS behind at x = −160: faces +x; in a Y-up lab with the same markers, too
    markers = _pelvis_set([0, 125, 900], [0, -125, 900], {"SACR": [-160, 0, 920]})
    assert facing_axes(markers, "+z") == LabAxes("+z", "+x")
    turned = _pelvis_set([-125, 900, 0], [125, 900, 0], {"SACR": [0, 920, 160]})  # faces −z, y up
    assert facing_axes(turned, "+y") == LabAxes("+y", "-z")
    with pytest.raises(GaitlabError, match="which way the subject faces"):
        facing_axes(_pelvis_set([np.nan] * 3, [0, -125, 900], {"SACR": [-160, 0, 920]}), "+z")


def test_facing_axes_of_a_walking_trial_is_its_travel():
    markers = resolve_markers(read_real(str(real_trial_path("PiG_Motion3_FF.c3d"))))
    assert facing_axes(markers, "+z") == LabAxes("+z", "+y")
