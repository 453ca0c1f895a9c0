"""Nexus CSV as Nexus 2 and Nexus 1.x write it, built from the real C3D trials (tests/nexus_exports.py):
every feature of a real export is read or skipped with one note per kind, and the trial read
from the CSV processes to the same hip centres, contacts and half cycle as the C3D itself."""

from __future__ import annotations

import numpy as np
import pytest
from nexus_exports import write_nexus1_export, write_nexus2_export

from gaitlab.pipeline.io.read import read_trial
from gaitlab.pipeline.process import process_trial

from data_paths import real_trial_path

FILES = ["walk.c3d", "PiG_Motion3_FF.c3d", "PlugInC3D.c3d", "Qualisys.c3d"]


@pytest.fixture(scope="module", params=FILES)
def real(request):
    return request.param, read_trial(real_trial_path(request.param))


def _same_markers_and_plates(csv_trial, c3d_trial):
    assert csv_trial.marker_labels == tuple(
        label if ":" in label else f"Subject:{label}" for label in c3d_trial.marker_labels
    )
    assert np.array_equal(csv_trial.markers_mm, c3d_trial.markers_mm, equal_nan=True)
    assert len(csv_trial.plates) == len(c3d_trial.plates)
    for ours, theirs in zip(csv_trial.plates, c3d_trial.plates, strict=True):
        assert np.array_equal(ours.force_N, theirs.force_N, equal_nan=True)
        assert np.array_equal(ours.moment_Nmm, theirs.moment_Nmm, equal_nan=True)
        assert np.array_equal(ours.cop_mm, theirs.cop_mm, equal_nan=True)
    assert [(e.side, e.kind) for e in csv_trial.events] == [(e.side, e.kind) for e in c3d_trial.events]


def test_nexus2_export_reads_what_is_needed_and_notes_the_rest(real, tmp_path):
    name, c3d_trial = real
    path = tmp_path / (name + ".csv")
    write_nexus2_export(c3d_trial, path)
    assert path.read_bytes().count(b",,,,\r\n") > 0  # padded lines, CRLF
    trial = read_trial(path)
    _same_markers_and_plates(trial, c3d_trial)
    notes = trial.warnings
    for kind in (
        "magnitude block",
        "trajectory-count column",
        "components X' Y' Z'",
        "Joints section was skipped",
        "Model Outputs section was skipped",
        "Segments section was skipped",
    ):
        assert sum(kind in note for note in notes) == 1, (kind, notes)
    if c3d_trial.plates:
        assert sum("Combined Force/Moment/CoP" in note for note in notes) == 1
        assert sum("other device block(s) skipped (e.g. 'EMG2000" in note for note in notes) == 1
    assert sum("file events skipped" in note for note in notes) == 1  # the General 'Event'


def test_nexus1_export_without_sub_frames_or_units(real, tmp_path):
    name, c3d_trial = real
    path = tmp_path / (name + ".csv")
    write_nexus1_export(c3d_trial, path)
    assert path.read_text().startswith("TRAJECTORIES\n")
    _same_markers_and_plates(read_trial(path), c3d_trial)


def test_the_csv_processes_like_the_c3d(real, tmp_path):
    """Same hip centres (markers only), contacts within one analog sample, same half cycle."""
    name, c3d_trial = real
    path = tmp_path / (name + ".csv")
    write_nexus2_export(c3d_trial, path)
    from_csv = process_trial(path)
    from_c3d = process_trial(real_trial_path(name))
    for side in ("left", "right"):
        assert np.allclose(
            _rows(getattr(from_csv.hip_centres_mm, side)),
            _rows(getattr(from_c3d.hip_centres_mm, side)),
            atol=1e-6,
            equal_nan=True,
        )
    assert len(from_csv.contacts) == len(from_c3d.contacts)
    step = 1.0 / c3d_trial.analog_rate_hz
    for ours, theirs in zip(from_csv.contacts, from_c3d.contacts, strict=True):
        assert (ours.plate, ours.side, ours.clean) == (theirs.plate, theirs.side, theirs.clean)
        assert ours.start_s == pytest.approx(theirs.start_s, abs=step + 1e-9)
    assert (from_csv.cycle is None) == (from_c3d.cycle is None)
    if from_c3d.cycle is not None:
        assert from_csv.cycle.lead_side == from_c3d.cycle.lead_side
        assert from_csv.cycle.start_s == pytest.approx(from_c3d.cycle.start_s, abs=step + 1e-9)


def _rows(track) -> np.ndarray:
    """A document's (n_frames, 3) track, None (a gap) as NaN."""
    return np.array([[np.nan] * 3 if row is None else row for row in track], dtype=float)
