"""POINT:UNITS in m or cm: markers AND plate corners read correctly everywhere (real trials rewritten
by the project's writer in each unit process to the figures of the mm file)."""

from __future__ import annotations

import numpy as np
import pytest

from gaitlab.pipeline.io.c3d_writer import write_c3d
from gaitlab.pipeline.io.read import read_trial
from gaitlab.pipeline.process import process_trial

from data_paths import real_trial_path


def _rows(track) -> np.ndarray:
    return np.array([[np.nan] * 3 if row is None else row for row in track], dtype=float)


@pytest.mark.parametrize("name", ["PiG_Motion3_FF.c3d", "walk.c3d"])
def test_metres_and_centimetres_give_the_figures_of_millimetres(name, tmp_path):
    trial = read_trial(real_trial_path(name))
    documents, trials = {}, {}
    for unit in ("mm", "cm", "m"):
        path = tmp_path / f"{unit}.c3d"
        write_c3d(trial, path, length_unit=unit)
        trials[unit] = read_trial(path)
        documents[unit] = process_trial(path)
    reference, trial_mm = documents["mm"], trials["mm"]
    for unit in ("cm", "m"):
        ours = trials[unit]
        assert np.allclose(ours.markers_mm, trial_mm.markers_mm, atol=1e-3, equal_nan=True)
        for plate, expected in zip(ours.plates, trial_mm.plates, strict=True):
            assert np.allclose(plate.corners_mm, expected.corners_mm, atol=1e-3)
            assert np.allclose(plate.moment_Nmm, expected.moment_Nmm, rtol=1e-5, atol=1e-2)
        document = documents[unit]
        for side in ("left", "right"):
            assert np.allclose(
                _rows(getattr(document.hip_centres_mm, side)),
                _rows(getattr(reference.hip_centres_mm, side)),
                atol=1e-3,
                equal_nan=True,
            )
        assert [(c.plate, c.side, c.clean) for c in document.contacts] == [
            (c.plate, c.side, c.clean) for c in reference.contacts
        ]
        step = 1.0 / trial.analog_rate_hz
        for ours_contact, theirs in zip(document.contacts, reference.contacts, strict=True):
            assert ours_contact.start_s == pytest.approx(theirs.start_s, abs=step + 1e-9)
        assert document.cycle.start_s == pytest.approx(reference.cycle.start_s, abs=step + 1e-9)
