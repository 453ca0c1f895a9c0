"""Every convention of the marker table, on real trials faithfully relabelled (same points, same
plates, only the labels changed, written by the project's C3D writer into tmp_path): recognised with
no map, named in the trial document, and processed to exactly the figures of the original labels."""

from __future__ import annotations

import dataclasses

import pytest

from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.io.c3d_writer import write_c3d
from gaitlab.pipeline.io.read import read_trial
from gaitlab.pipeline.kinematics.marker_conventions import CONVENTIONS, body_index
from gaitlab.pipeline.process import process_trial

from data_paths import real_trial_path

FIGURES = (
    "lab_axes",
    "pelvis",
    "hip_centres_mm",
    "contacts",
    "events",
    "cycle",
    "sagittal",
    "normalised",
    "body_weight",
    "speed_m_s",
)

# PiG lower body (PiG_Motion3_FF.c3d: PSIS) and PlugInC3D.c3d (SACR) → each convention's labels.
# Markers a convention has no landmark for (PiG thigh/shank wands) get labels no table lists.
RELABEL = {
    "Plug-in Gait": ("PiG_Motion3_FF.c3d", lambda s, b: f"Subject:{s}{b}"),
    "CAST / ISB (Qualisys)": (
        "PiG_Motion3_FF.c3d",
        lambda s, b: (
            f"{s}_"
            + {
                "ASI": "IAS",
                "PSI": "IPS",
                "KNE": "FLE",
                "ANK": "FAL",
                "HEE": "FCC",
                "TOE": "FM2",
                "THI": "THC1",
                "TIB": "TTC1",
            }[b]
        ),
    ),
    "Codamotion": (
        "PiG_Motion3_FF.c3d",
        lambda s, b: (
            f"{s}."
            + {
                "ASI": "ASIS",
                "PSI": "PSIS",
                "KNE": "Knee",
                "ANK": "Ankle",
                "HEE": "Heel",
                "TOE": "Toe",
                "THI": "Thigh.Wand.1",
                "TIB": "Shank.Wand.1",
            }[b]
        ),
    ),
    "Cleveland / Visual3D": (
        "PiG_Motion3_FF.c3d",
        lambda s, b: (
            s
            + {
                "ASI": "ASI",
                "PSI": "PSI",
                "KNE": "LFC",
                "ANK": "LMA",
                "HEE": "CAL",
                "TOE": "MT2",
                "THI": "TH1",
                "TIB": "SH1",
            }[b]
        ),
    ),
    "Helen Hayes / Motion Analysis": (
        "PlugInC3D.c3d",
        lambda s, b: (
            {"SACR": "V.Sacral"}.get(b)
            or f"{s}."
            + {
                "ASI": "ASIS",
                "KNE": "Knee",
                "ANK": "Ankle",
                "HEE": "Heel",
                "TOE": "Toe",
                "THI": "Thigh",
                "TIB": "Shank",
            }[b]
        ),
    ),
    "BTS / Davis": (
        "PlugInC3D.c3d",
        lambda s, b: (
            {"SACR": "sacrum"}.get(b)
            or f"{s.lower()} "
            + {
                "ASI": "asis",
                "KNE": "knee 1",
                "ANK": "mall",
                "HEE": "heel",
                "TOE": "met",
                "THI": "bar 1",
                "TIB": "bar 2",
            }[b]
        ),
    ),
}


def _relabelled(trial, rename):
    labels = []
    for label in trial.marker_labels:
        base = label if label == "SACR" else label[1:]
        side = "" if label == "SACR" else label[0]
        known = label == "SACR" or (
            side in "LR" and base in ("ASI", "PSI", "KNE", "ANK", "HEE", "TOE", "THI", "TIB")
        )
        labels.append(rename(side, base) if known else f"other_{label}")
    return dataclasses.replace(trial, marker_labels=tuple(labels))


@pytest.fixture(scope="module")
def originals(tmp_path_factory):
    """Each source file rewritten by the project's writer with its own labels, and its figures."""
    folder = tmp_path_factory.mktemp("originals")
    found = {}
    for name in {source for source, _ in RELABEL.values()}:
        trial = _relabelled(read_trial(real_trial_path(name)), lambda s, b: s + b if s else b)
        path = folder / name
        write_c3d(trial, path)
        found[name] = (trial, process_trial(path).model_dump(mode="json"))
    return found


@pytest.mark.parametrize("convention", sorted(RELABEL))
def test_relabelled_real_trial_processes_to_the_same_figures(convention, originals, tmp_path):
    source, rename = RELABEL[convention]
    trial, expected = originals[source]
    relabelled = _relabelled(trial, rename)
    path = tmp_path / "relabelled.c3d"
    write_c3d(relabelled, path)
    document = process_trial(path).model_dump(mode="json")
    assert document["marker_convention"] == convention
    used = document["markers_used"]
    assert set(used.values()) <= set(relabelled.marker_labels)
    assert len(used) >= len(expected["markers_used"]) - 4  # thigh/shank wands may go
    for key in FIGURES:
        assert document[key] == expected[key], key


def test_the_table_never_names_two_markers_with_one_body():
    index = body_index()  # raises on a contradiction
    assert index[(True, "fle")][0] == "KNE" and index[(False, "vsac")][0] == "SACR"
    assert set(CONVENTIONS) >= {
        "Plug-in Gait",
        "Helen Hayes / Motion Analysis",
        "CAST / ISB (Qualisys)",
        "BTS / Davis",
        "Codamotion",
        "Cleveland / Visual3D",
    }


def test_two_labels_that_fit_equally_are_an_error_naming_both(originals, tmp_path):
    trial, _ = originals["PiG_Motion3_FF.c3d"]
    import numpy as np

    k = trial.marker_labels.index("LKNE")
    twice = dataclasses.replace(
        trial,
        marker_labels=trial.marker_labels + ("L_FLE",),
        marker_descriptions=tuple(trial.marker_descriptions) + ("",),
        markers_mm=np.concatenate([trial.markers_mm, trial.markers_mm[:, k : k + 1] + 1.0], axis=1),
    )
    path = tmp_path / "twice.c3d"
    write_c3d(twice, path)
    with pytest.raises(GaitlabError) as info:
        process_trial(path)
    message = str(info.value)
    assert "'LKNE' (Plug-in Gait)" in message and "'L_FLE' (CAST / ISB (Qualisys))" in message
    assert '--markers MAP.json holding {"LKNE": "LKNE"}' in message
    settled = process_trial(path, marker_map={"LKNE": "LKNE"})
    assert settled.markers_used["LKNE"] == "LKNE"


QUALISYS_TO = {
    "Cleveland / Visual3D": {
        "IAS": "ASI",
        "IPS": "PSI",
        "FLE": "LFC",
        "FME": "MFC",
        "FAL": "LMA",
        "TAM": "MMA",
        "FCC": "CAL",
        "FM1": "MT1",
        "FM5": "MT5",
    },
}


def _qualisys_relabelled(trial, table, separator=""):
    labels = []
    for label in trial.marker_labels:
        side, _, body = label.partition("_")
        labels.append(f"{side}{separator}{table[body]}" if body in table else label)
    return dataclasses.replace(trial, marker_labels=tuple(labels))


def test_medial_markers_give_mid_points_in_another_convention(tmp_path):
    """Qualisys (CAST, with medial epicondyles and malleoli) as Cleveland/Visual3D labels."""
    trial = read_trial(real_trial_path("Qualisys.c3d"))
    original, relabelled = tmp_path / "original.c3d", tmp_path / "cleveland.c3d"
    write_c3d(trial, original)
    write_c3d(_qualisys_relabelled(trial, QUALISYS_TO["Cleveland / Visual3D"]), relabelled)
    expected = process_trial(original).model_dump(mode="json")
    document = process_trial(relabelled).model_dump(mode="json")
    assert expected["marker_convention"] == "CAST / ISB (Qualisys)"
    assert document["marker_convention"] == "Cleveland / Visual3D"
    assert {"LKNM", "RKNM", "LMED", "RMED"} <= document["markers_used"].keys()
    assert not any("no medial marker" in w for w in document["warnings"])
    for key in FIGURES:
        assert document[key] == expected[key], key


def test_repeated_labels_told_apart_by_their_descriptions(tmp_path):
    """A file that labels both epicondyles LKNE and both malleoli LANK, saying which in
    POINT:DESCRIPTIONS, processes like the one with distinct labels."""
    trial = read_trial(real_trial_path("Qualisys.c3d"))
    names = {
        "FLE": ("KNE", "lateral epicondyle"),
        "FME": ("KNE", "medial epicondyle"),
        "FAL": ("ANK", "lateral malleolus"),
        "TAM": ("ANK", "medial malleolus"),
    }
    labels, descriptions = [], []
    for label, description in zip(trial.marker_labels, trial.marker_descriptions, strict=True):
        side, _, body = label.partition("_")
        if body in names:
            labels.append(side + names[body][0])
            descriptions.append(f"{'Left' if side == 'L' else 'Right'} {names[body][1]}")
        else:
            labels.append(label)
            descriptions.append(description)
    repeated = dataclasses.replace(
        trial, marker_labels=tuple(labels), marker_descriptions=tuple(descriptions)
    )
    original, path = tmp_path / "original.c3d", tmp_path / "repeated.c3d"
    write_c3d(trial, original)
    write_c3d(repeated, path)
    expected = process_trial(original).model_dump(mode="json")
    document = process_trial(path).model_dump(mode="json")
    assert document["markers_used"]["LKNM"] == document["markers_used"]["LKNE"] == "LKNE"
    for key in FIGURES:
        assert document[key] == expected[key], key
