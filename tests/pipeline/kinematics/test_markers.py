"""Marker-label conventions → canonical names (gaitlab.pipeline.kinematics.markers)."""

from __future__ import annotations

import numpy as np
import pytest

from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.kinematics.markers import (
    CANONICAL,
    canonical_for_label,
    normalise_label,
    resolve_markers,
)
from tests.conftest import real_trial_path, shared_path

from kin_helpers import read_real, trial_from_points

REQUIRED_PIG = [
    "LASI",
    "RASI",
    "LPSI",
    "RPSI",
    "LKNE",
    "RKNE",
    "LANK",
    "RANK",
    "LHEE",
    "RHEE",
    "LTOE",
    "RTOE",
]


def _points(labels, n=3):
    rng = np.random.default_rng(0)
    return {label: rng.normal(size=(n, 3)) * 100 for label in labels}


@pytest.mark.parametrize(
    "label, expected",
    [
        ("LASI", "LASI"),
        ("Subject:RASI", "RASI"),
        ("L_IAS", "LASI"),
        ("R_IPS", "RPSI"),
        ("L.ASIS", "LASI"),
        ("R.PSIS", "RPSI"),
        ("l asis", "LASI"),
        ("Left ASIS", "LASI"),
        ("ASIS_R", "RASI"),
        ("sacrum", "SACR"),
        ("VSAC", "SACR"),
        ("SACR", "SACR"),
        ("L.Knee", "LKNE"),
        ("r knee", "RKNE"),
        ("L_FLE", "LKNE"),
        ("L_FME", "LKNM"),
        ("L.Ankle", "LANK"),
        ("R_FAL", "RANK"),
        ("R_TAM", "RMED"),
        ("RMED", "RMED"),
        ("L.Heel", "LHEE"),
        ("L_FCC", "LHEE"),
        ("L.Toe", "LTOE"),
        ("R_FM1", "RMT1"),
        ("R_FM5", "RMT5"),
        ("LTHI", "LTHI"),
        ("RTIB", "RTIB"),
        ("Bob:l heel", "LHEE"),
    ],
)
def test_conventions_map_to_canonical(label, expected):
    assert canonical_for_label(label) == expected


@pytest.mark.parametrize(
    "label", ["LKneeAngles", "RHipForce", "C7", "LTHI2", "LKJC", "*1", "PELO", "RIB CAGE", "heel", "LFEP"]
)
def test_non_markers_are_not_mapped(label):
    assert canonical_for_label(label) is None


def test_normalise_label_strips_prefix_and_separators():
    assert normalise_label("Pat01:L.ASIS") == ("L", "asis")
    assert normalise_label("ASIS_R") == ("R", "asis")
    assert normalise_label("sacrum") == (None, "sacrum")


def test_medial_markers_from_descriptions_when_labels_repeat():
    labels = [
        "LASI",
        "RASI",
        "SACR",
        "LKNE",
        "LKNE ",
        "RKNE",
        "LANK",
        "LANK ",
        "RANK",
        "LHEE",
        "RHEE",
        "LTOE",
        "RTOE",
    ]
    points = _points(labels)
    descriptions = {
        "LKNE ": "Left medial femoral epicondyle",
        "LANK ": "left medial malleolus",
        "LKNE": "Left lateral knee",
    }
    markers = resolve_markers(trial_from_points(points, descriptions))
    assert markers.labels["LKNM"] == "LKNE " and markers.labels["LKNE"] == "LKNE"
    assert markers.labels["LMED"] == "LANK " and markers.labels["LANK"] == "LANK"
    np.testing.assert_array_equal(markers.positions_mm["LKNM"], points["LKNE "])


def test_dotted_spaced_prefixed_conventions_resolve():
    labels = [
        "P1:L.ASIS",
        "P1:R.ASIS",
        "P1:sacrum",
        "P1:l knee",
        "P1:r knee",
        "P1:L.Ankle",
        "P1:R.Ankle",
        "P1:L.Heel",
        "P1:R.Heel",
        "P1:L.Toe",
        "P1:R.Toe",
    ]
    markers = resolve_markers(trial_from_points(_points(labels)))
    assert markers.labels["SACR"] == "P1:sacrum" and markers.labels["RANK"] == "P1:R.Ankle"
    assert markers.has("LTOE") and not markers.has("LPSI")


def test_user_map_overrides_builtins():
    labels = REQUIRED_PIG + ["WEIRD1"]
    points = _points(labels)
    markers = resolve_markers(trial_from_points(points), {"LTOE": "WEIRD1"})
    assert markers.labels["LTOE"] == "WEIRD1"
    np.testing.assert_array_equal(markers.positions_mm["LTOE"], points["WEIRD1"])


def test_user_map_errors_name_the_problem():
    trial = trial_from_points(_points(REQUIRED_PIG))
    with pytest.raises(GaitlabError, match="not a canonical marker name"):
        resolve_markers(trial, {"LEFTTOE": "LTOE"})
    with pytest.raises(GaitlabError, match=r"'NOPE'.*not in the file"):
        resolve_markers(trial, {"LTOE": "NOPE"})


def test_missing_required_marker_message():
    labels = [n for n in REQUIRED_PIG if n not in ("RKNE", "LPSI")]
    with pytest.raises(GaitlabError) as error:
        resolve_markers(trial_from_points(_points(labels)))
    message = str(error.value)
    assert "missing: RKNE; LPSI and RPSI, or SACR" in message
    assert "LASI" in message and "--markers MAP.json" in message


def test_marker_never_seen_counts_as_missing():
    points = _points(REQUIRED_PIG)
    points["LKNE"] = np.full((3, 3), np.nan)
    with pytest.raises(GaitlabError, match=r"LKNE.*never seen"):
        resolve_markers(trial_from_points(points))


def test_duplicate_candidates_pick_the_most_complete():
    points = _points(REQUIRED_PIG + ["L.ASIS"])
    points["LASI"][1] = np.nan
    markers = resolve_markers(trial_from_points(points))
    assert markers.labels["LASI"] == "L.ASIS" and markers.notes


@pytest.mark.parametrize(
    "name, posterior",
    [
        ("PiG_Motion3_FF.c3d", "LPSI"),
        ("walk.c3d", "LPSI"),
        ("PlugInC3D.c3d", "SACR"),
        ("PiG_Calibration3_FF.c3d", "LPSI"),
    ],
)
def test_real_plug_in_gait_files(name, posterior):
    markers = resolve_markers(read_real(str(real_trial_path(name))))
    for canonical in (
        "LASI",
        "RASI",
        "LKNE",
        "RKNE",
        "LANK",
        "RANK",
        "LHEE",
        "RHEE",
        "LTOE",
        "RTOE",
        posterior,
    ):
        assert markers.labels[canonical] == canonical
    assert not markers.has("LKNM") and not markers.has("LMT1")
    assert set(markers.labels) <= set(CANONICAL)


def test_real_qualisys_isb_names_and_medial_markers():
    markers = resolve_markers(read_real(str(shared_path("data", "real", "Qualisys.c3d"))))
    expected = {
        "LASI": "L_IAS",
        "RPSI": "R_IPS",
        "LKNE": "L_FLE",
        "LKNM": "L_FME",
        "RANK": "R_FAL",
        "RMED": "R_TAM",
        "LHEE": "L_FCC",
        "LMT1": "L_FM1",
        "RMT5": "R_FM5",
    }
    assert {k: markers.labels[k] for k in expected} == expected
    assert not markers.has("LTOE")
