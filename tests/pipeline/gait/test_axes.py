"""detect_lab_axes: vertical from plates / body, progression from pelvis travel, any lab orientation."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.gait.axes import LabAxes, detect_lab_axes

from gait_synth import EXPECTED_AXES, ORIENTATIONS, Markers, make_walk, real_path


@pytest.mark.parametrize("orientation", sorted(ORIENTATIONS))
def test_synthetic_walker_in_every_lab_orientation(orientation):
    walk = make_walk(orientation)
    axes = detect_lab_axes(walk.trial, Markers(walk.trial))
    assert (axes.vertical, axes.progression) == EXPECTED_AXES[orientation]


@pytest.mark.parametrize("orientation", sorted(ORIENTATIONS))
def test_without_plates_the_body_gives_the_vertical(orientation):
    walk = make_walk(orientation, with_plates=False)
    axes = detect_lab_axes(walk.trial, Markers(walk.trial))
    assert (axes.vertical, axes.progression) == EXPECTED_AXES[orientation]


@pytest.mark.parametrize("orientation", sorted(ORIENTATIONS))
def test_without_named_markers_the_marker_cloud_still_gives_the_axes(orientation):
    walk = make_walk(orientation, with_plates=False)
    axes = detect_lab_axes(walk.trial, None)
    assert (axes.vertical, axes.progression) == EXPECTED_AXES[orientation]


def test_plates_with_a_flipped_force_sign_are_overruled_by_the_body():
    walk = make_walk("z-up +x")
    flipped = tuple(dataclasses.replace(p, force_N=-p.force_N) for p in walk.trial.plates)
    trial = dataclasses.replace(walk.trial, plates=flipped)
    assert detect_lab_axes(trial, Markers(trial)).vertical == "+z"
    assert detect_lab_axes(trial, None).vertical == "-z"  # plates alone: trusted as stored


def test_nothing_to_decide_from_is_a_user_error():
    walk = make_walk("z-up +x", with_plates=False)
    empty = dataclasses.replace(
        walk.trial, markers_mm=np.full((10, 0, 3), np.nan), marker_labels=(), marker_descriptions=()
    )
    with pytest.raises(GaitlabError, match="up"):
        detect_lab_axes(empty, None)


def test_lab_axes_to_sagittal_keeps_its_api():
    axes = LabAxes(vertical="+y", progression="-x")
    assert np.allclose(axes.to_sagittal(np.array([[-100.0, 900.0, 5.0]])), [[100.0, 900.0]])


@pytest.mark.parametrize("name", ["walk.c3d", "PiG_Motion3_FF.c3d", "PlugInC3D.c3d", "Qualisys.c3d"])
def test_real_files_walk_from_plate_to_plate(name):
    """Independent check: the subject meets the plates in the order of their progression coordinate."""
    from gaitlab.pipeline.io.read import read_trial
    from gaitlab.pipeline.kinematics.markers import resolve_markers

    trial = read_trial(real_path(name))
    axes = detect_lab_axes(trial, resolve_markers(trial))
    assert axes.vertical == "+z"  # every real file here is Z-up
    up = axes.vertical_unit
    onsets = []
    for plate in trial.plates:
        load = -(plate.force_N @ up)  # GRF on the body along up
        if (load > 100).any():
            onsets.append((np.argmax(load > 100), plate.corners_mm.mean(axis=0)))
    onsets.sort(key=lambda item: item[0])
    along = [centre @ axes.progression_unit for _, centre in onsets]
    assert len(along) >= 2 and np.all(np.diff(along) > 0)
