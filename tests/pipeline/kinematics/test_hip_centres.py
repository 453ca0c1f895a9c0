"""Hip joint centres: Harrington 2007 (formulas.md §1, not thesis Eq. 6.7) and Davis 1991 (§2)."""

from __future__ import annotations

import numpy as np
import pytest

from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.kinematics.hip_centres import davis_pelvis_mm, harrington_pelvis_mm, hip_centres_mm
from gaitlab.pipeline.kinematics.markers import MarkerSet, resolve_markers
from gaitlab.pipeline.kinematics.pelvis import PelvisDimensions, pelvis_dimensions, pelvis_frame
from tests.conftest import real_trial_path

from kin_helpers import read_real


def _marker_set(positions: dict) -> MarkerSet:
    arrays = {k: np.atleast_2d(np.asarray(v, float)) for k, v in positions.items()}
    return MarkerSet(labels={k: k for k in arrays}, positions_mm=arrays)


def test_harrington_worked_example():
    # formulas.md §1: PW = 250, PD = 160 → right HJC (−48.3, +89.8 right, −85.9 down)
    right = harrington_pelvis_mm(PelvisDimensions(250.0, 160.0), "right")
    np.testing.assert_allclose(right, [-48.3, -85.9, 89.8], atol=0.05)
    left = harrington_pelvis_mm(PelvisDimensions(250.0, 160.0), "left")
    np.testing.assert_allclose(left, [-48.3, -85.9, -89.8], atol=0.05)


def test_davis_worked_example():
    # formulas.md §2: LL = 900, PW = 250, PiG constants → right (X −46.8, Y −82.7, Z −96.6), PiG frame
    right = davis_pelvis_mm(PelvisDimensions(250.0, 160.0), "right", 900.0)
    np.testing.assert_allclose(right, [-46.8, -96.6, 82.7], atol=0.05)  # ISB: x = X, y = Z, z = −Y


def test_hand_computation_on_pig_motion3_frame_100():
    """Thesis Eqs 6.1–6.8 in the thesis's own frame, with the README's corrected Eq. 6.7, by hand.

    Markers of PiG_Motion3_FF.c3d frame 100 (mm):
      LASI (49.862, −159.310, 962.860)  RASI (293.680, −173.575, 966.890)
      LPSI (113.060, −367.633, 972.778) RPSI (218.900, −371.400, 962.810)
    O = (171.771, −166.4425, 964.875) (Eq. 6.1);  S = (165.980, −369.5165, 967.794) (Eq. 6.2)
    RASI − LASI = (243.818, −14.265, 4.030): PW = 244.268;  |O − S| = PD = 203.178
    ŷ = (0.99816, −0.05840, 0.01650);  ẑ = ŷ × (O − S)/|…| = (−0.01571, 0.01477, 0.99977);
    x̂ = ẑ × ŷ = (0.05863, 0.99815, −0.01390)
    H^P right = (−0.24·203.178 − 9.9, +(0.33·244.268 + 7.3), −0.30·244.268 − 10.9)
              = (−58.663, 87.908, −84.180); left: the middle term negated
    H = O + [x̂ ŷ ẑ]·H^P → right (257.396, −231.380, 882.978), left (81.903, −221.112, 880.078)
    """
    markers = _marker_set(
        {
            "LASI": [49.862, -159.31, 962.86],
            "RASI": [293.68, -173.575, 966.89],
            "LPSI": [113.06, -367.633, 972.778],
            "RPSI": [218.9, -371.4, 962.81],
        }
    )
    pelvis = pelvis_dimensions(markers)
    assert pelvis.width_mm == pytest.approx(244.268, abs=1e-3)
    assert pelvis.depth_mm == pytest.approx(203.178, abs=1e-3)
    hips = hip_centres_mm(markers, pelvis)
    np.testing.assert_allclose(hips.right[0], [257.396, -231.380, 882.978], atol=0.01)
    np.testing.assert_allclose(hips.left[0], [81.903, -221.112, 880.078], atol=0.01)


@pytest.mark.parametrize("name", ["PiG_Motion3_FF.c3d", "PlugInC3D.c3d", "walk.c3d"])
@pytest.mark.parametrize("method", ["harrington", "davis"])
def test_hip_is_posterior_inferior_lateral_of_mid_asis(name, method):
    markers = resolve_markers(read_real(str(real_trial_path(name))))
    hips = hip_centres_mm(markers, pelvis_dimensions(markers), method=method)
    frame = pelvis_frame(markers)
    for side, outward in (("left", -1.0), ("right", 1.0)):
        local = np.einsum("nji,nj->ni", frame.rotation, getattr(hips, side) - frame.origin_mm)
        local = local[np.isfinite(local).all(axis=1)]
        assert (local[:, 0] < -20).all() and (local[:, 1] < -50).all()  # posterior, inferior
        assert (outward * local[:, 2] > 50).all()  # lateral


@pytest.mark.parametrize(
    "name, tolerance_mm", [("PiG_Calibration3_FF.c3d", 0.05), ("PiG_Motion3_FF.c3d", 1.0)]
)
def test_davis_matches_vicon_plug_in_gait_output(name, tolerance_mm):
    """An independent implementation: Vicon's own PiG hip centres (LFEP/RFEP) in the same files."""
    trial = read_real(str(real_trial_path(name)))
    markers = resolve_markers(trial)
    leg_length = np.mean([trial.subject.leg_length_left_mm, trial.subject.leg_length_right_mm])
    hips = hip_centres_mm(markers, pelvis_dimensions(markers), "davis", leg_length_mm=leg_length)
    for side, label in (("left", "LFEP"), ("right", "RFEP")):
        vicon = trial.markers_mm[:, trial.marker_labels.index(label)]
        error = np.linalg.norm(getattr(hips, side) - vicon, axis=1)
        assert np.nanmedian(error) < tolerance_mm


@pytest.mark.parametrize("name", ["PiG_Motion3_FF.c3d", "PlugInC3D.c3d", "walk.c3d"])
def test_davis_and_harrington_differ_by_a_plausible_amount(name):
    markers = resolve_markers(read_real(str(real_trial_path(name))))
    pelvis = pelvis_dimensions(markers)
    harrington, davis = hip_centres_mm(markers, pelvis), hip_centres_mm(markers, pelvis, "davis")
    difference = np.nanmedian(np.linalg.norm(harrington.right - davis.right, axis=1))
    assert 5.0 < difference < 40.0  # published HJC methods differ by ~1–3 cm
    assert davis.leg_length_source.startswith("estimated")
    assert 700 < davis.leg_length_mm < 1100


def test_bad_method_and_leg_length():
    markers = _marker_set({"LASI": [0, 125, 900], "RASI": [0, -125, 900], "SACR": [-160, 0, 900]})
    pelvis = pelvis_dimensions(markers)
    with pytest.raises(GaitlabError, match="unknown hip-centre method"):
        hip_centres_mm(markers, pelvis, method="bell")
    with pytest.raises(GaitlabError, match="implausible"):
        hip_centres_mm(markers, pelvis, method="davis", leg_length_mm=90.0)
    with pytest.raises(GaitlabError, match="leg length"):
        hip_centres_mm(markers, pelvis, method="davis")  # no ankle markers to estimate it


def test_nan_where_pelvis_markers_missing():
    markers = _marker_set(
        {"LASI": [[0, 125, 900], [np.nan] * 3], "RASI": [[0, -125, 900]] * 2, "SACR": [[-160, 0, 900]] * 2}
    )
    hips = hip_centres_mm(markers, PelvisDimensions(250.0, 160.0))
    assert np.isfinite(hips.left[0]).all() and np.isnan(hips.left[1]).all()
    np.testing.assert_allclose(hips.mean[0], [-0.24 * 160 - 9.9, 0, 900 - 0.30 * 250 - 10.9])
