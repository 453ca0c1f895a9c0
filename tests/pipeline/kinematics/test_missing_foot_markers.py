"""Trials without heel markers still process (what needs the heel is absent, with a warning); a
missing toe is replaced by another forefoot marker with a warning; only a trial without pelvis,
knee or ankle markers is an error."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.io.c3d_writer import write_c3d
from gaitlab.pipeline.io.read import read_trial
from gaitlab.pipeline.process import process_trial

from data_paths import real_trial_path


def _rows(track) -> np.ndarray:
    return np.array([[np.nan] * 3 if row is None else row for row in track], dtype=float)


def _renamed(name, tmp_path, rename):
    trial = read_trial(real_trial_path(name))
    labels = tuple(rename.get(label, label) for label in trial.marker_labels)
    original, changed = tmp_path / "original.c3d", tmp_path / "changed.c3d"
    write_c3d(trial, original)
    write_c3d(dataclasses.replace(trial, marker_labels=labels), changed)
    return process_trial(original), changed


@pytest.mark.parametrize("name", ["PiG_Motion3_FF.c3d", "walk.c3d"])
def test_no_heel_marker_still_processes(name, tmp_path):
    expected, path = _renamed(name, tmp_path, {"LHEE": "L_FOOT_BACK", "RHEE": "R_FOOT_BACK"})
    document = process_trial(path)
    assert "LHEE" not in document.markers_used and "RHEE" not in document.markers_used
    for side in ("left", "right"):
        assert np.array_equal(
            _rows(getattr(document.hip_centres_mm, side)),
            _rows(getattr(expected.hip_centres_mm, side)),
            equal_nan=True,
        )
    # plate contacts assign the foot by the ankle→toe line: the same contacts and half cycle
    assert [(c.plate, c.side, c.clean, c.start_s) for c in document.contacts] == [
        (c.plate, c.side, c.clean, c.start_s) for c in expected.contacts
    ]
    assert document.cycle == expected.cycle
    notes = [w for w in document.warnings if "no heel marker" in w]
    assert len(notes) == 3 and notes[0].startswith("LHEE: no heel marker")
    assert document.sagittal is not None and document.normalised is not None


def test_heel_markers_never_seen_count_as_absent(tmp_path):
    trial = read_trial(real_trial_path("PiG_Motion3_FF.c3d"))
    markers = trial.markers_mm.copy()
    for label in ("LHEE", "RHEE"):
        markers[:, trial.marker_labels.index(label)] = np.nan
    path = tmp_path / "unseen.c3d"
    write_c3d(dataclasses.replace(trial, markers_mm=markers), path)
    document = process_trial(path)
    assert document.cycle is not None
    assert any(w.startswith("RHEE: no heel marker") for w in document.warnings)


def test_a_missing_toe_is_replaced_by_another_forefoot_marker():
    document = process_trial(real_trial_path("Qualisys.c3d"))  # L_FM1/L_FM5, no toe marker
    assert document.markers_used["LMT1"] == "L_FM1" and "LTOE" not in document.markers_used
    assert any(w.startswith("LTOE: no toe marker; the toe is LMT1 ('L_FM1')") for w in document.warnings)


@pytest.mark.parametrize(
    "gone, missing", [(("LKNE",), "LKNE"), (("RANK",), "RANK"), (("LPSI", "RPSI"), "LPSI and RPSI, or SACR")]
)
def test_only_pelvis_knee_or_ankle_missing_is_an_error(gone, missing, tmp_path):
    _, path = _renamed("PiG_Motion3_FF.c3d", tmp_path, {label: f"X{k}" for k, label in enumerate(gone)})
    with pytest.raises(GaitlabError, match="required marker") as info:
        process_trial(path)
    assert missing in str(info.value)
