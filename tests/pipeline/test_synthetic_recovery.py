"""End to end: a synthetic C3D with known centres → `process_trial` → the same centres and angles.

Y-up and Z-up labs, walking along ±x and ±y (±z in a Y-up lab). Tolerances: joint centres < 0.01 mm,
segment angles < 0.01° (the C3D stores float32 positions: ~1e-4 mm at these coordinates).
"""

from __future__ import annotations

import numpy as np
import pytest

from gaitlab.pipeline import process
from gaitlab.pipeline.testing.synthetic_trial import AXIS_CASES, make_synthetic_trial, write_synthetic_c3d

CENTRE_TOL_MM = 0.01
ANGLE_TOL_DEG = 0.01


def _points(rows, width):
    return np.array([[np.nan] * width if r is None else r for r in rows], dtype=float)


def _numbers(values):
    return np.array([np.nan if v is None else v for v in values], dtype=float)


@pytest.fixture(scope="module", params=AXIS_CASES + (("+z", "+x", "isb", "sacrum"),), ids="-".join)
def processed(request, tmp_path_factory):
    vertical, progression, *style = request.param
    options = {"label_style": style[0], "pelvis_posterior": style[1]} if style else {}
    synthetic = make_synthetic_trial(vertical, progression, **options)
    path = tmp_path_factory.mktemp("synthetic") / f"walk_{vertical}_{progression}.c3d"
    write_synthetic_c3d(synthetic, path)
    return synthetic, process.process_trial(path).model_dump()


def test_lab_axes_and_pelvis(processed):
    synthetic, doc = processed
    assert doc["lab_axes"] == {
        "vertical": synthetic.truth.axes.vertical,
        "progression": synthetic.truth.axes.progression,
    }
    assert doc["pelvis"]["width_mm"] == pytest.approx(240.0, abs=1e-3)
    assert doc["pelvis"]["depth_mm"] == pytest.approx(160.0, abs=1e-3)


def test_hip_centres_recovered_in_the_lab(processed):
    synthetic, doc = processed
    for side in ("left", "right"):
        error = np.abs(_points(doc["hip_centres_mm"][side], 3) - synthetic.truth.lab_mm[side]["hip"])
        assert np.nanmax(error) < CENTRE_TOL_MM and np.isfinite(error).all()


def test_half_cycle_is_the_thesis_one(processed):
    synthetic, doc = processed
    cycle, truth = doc["cycle"], synthetic.truth.cycle
    assert cycle is not None, doc.get("cycle_error")
    assert cycle["lead_side"] == truth["lead_side"]
    for key in ("start_s", "toe_off_s", "end_s"):  # force-plate threshold: a few ms late/early
        assert abs(cycle[key] - truth[key]) < 0.005, key


def _window_frames(synthetic, doc):
    time_s = np.array(doc["sagittal"]["time_s"])
    frames = np.rint(time_s * synthetic.spec.marker_rate_hz).astype(int)
    np.testing.assert_allclose(synthetic.truth.time_s[frames], time_s, atol=1e-9)
    return frames


def test_sagittal_joint_centres_recovered(processed):
    synthetic, doc = processed
    frames = _window_frames(synthetic, doc)
    truth = synthetic.truth.sagittal_mm(frames, lead_side=doc["cycle"]["lead_side"])
    got = doc["sagittal"]["joint_centres_mm"]
    for name in ("lead_met", "lead_ankle", "lead_knee", "hip", "trail_knee", "trail_ankle", "trail_met"):
        error = np.abs(_points(got[name], 2) - truth[name])
        assert np.isfinite(error).all() and error.max() < CENTRE_TOL_MM, name
    hat_lift = _points(got["hat_cm"], 2) - _points(got["hip"], 2)
    np.testing.assert_allclose(hat_lift[:, 0], 0.0, atol=1e-9)
    assert np.all(hat_lift[:, 1] > 250)


def test_segment_angles_recovered(processed):
    synthetic, doc = processed
    frames = _window_frames(synthetic, doc)
    truth = synthetic.truth.segment_angles_deg(frames, lead_side=doc["cycle"]["lead_side"])
    for name, expected in truth.items():
        error = np.abs(_numbers(doc["sagittal"]["segment_angles_deg"][name]) - expected)
        assert np.isfinite(error).all() and error.max() < ANGLE_TOL_DEG, name


def test_grf_recovered_in_percent_body_weight(processed):
    synthetic, doc = processed
    frames = _window_frames(synthetic, doc)
    truth, ratio = synthetic.truth, int(synthetic.spec.analog_rate_hz / synthetic.spec.marker_rate_hz)
    weight = synthetic.spec.mass_kg * 9.81
    for role, plates in (("lead", [2]), ("trail", [1, 3])):
        grf = sum(truth.grf_on_body_N[p] for p in plates)[frames * ratio]
        for axis, unit in (("x", truth.axes.progression_unit), ("y", truth.axes.vertical_unit)):
            got = _numbers(doc["sagittal"]["grf_percent_bw"][role][axis])
            assert np.nanmax(np.abs(got - 100 * grf @ unit / weight)) < 0.01, (role, axis)


def test_normalised_channels_are_the_window_resampled(processed):
    from gaitlab.pipeline.kinematics.normalise import normalise_half_cycle

    synthetic, doc = processed
    frames = _window_frames(synthetic, doc)
    cycle, every_frame = doc["cycle"], np.arange(synthetic.truth.time_s.size)
    truth = synthetic.truth.sagittal_mm(every_frame, lead_side=cycle["lead_side"], origin_frame=frames[0])
    assert doc["normalised"]["percent"] == list(range(51))
    for name in ("lead_ankle", "hip", "trail_knee"):  # 0 % and 50 % fall on the events themselves
        expected = normalise_half_cycle(synthetic.truth.time_s, truth[name], cycle["start_s"], cycle["end_s"])
        got = _points(doc["normalised"]["joint_centres_mm"][name], 2)
        assert np.nanmax(np.abs(got - expected)) < CENTRE_TOL_MM, name
