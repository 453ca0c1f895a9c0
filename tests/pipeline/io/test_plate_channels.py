"""Force plates: every real file's plates against ezc3d's own force-platform filter, and channels
whose ANALOG:UNITS say volts decided by the plate-vs-body-weight check."""

from __future__ import annotations

import dataclasses

import ezc3d
import numpy as np
import pytest

from gaitlab.pipeline.io.c3d_writer import write_c3d
from gaitlab.pipeline.io.read import read_trial

from data_paths import real_trial_path

FILES = ["walk.c3d", "PiG_Motion3_FF.c3d", "PlugInC3D.c3d", "Qualisys.c3d"]


@pytest.mark.parametrize("name", FILES)
def test_forces_match_ezc3d_extract_forceplat_data(name):
    """PlateRecord = the load ON the plate (mm, N, N·mm); ezc3d gives the reaction, POINT:UNITS."""
    path = real_trial_path(name)
    trial = read_trial(path)
    reference = ezc3d.c3d(str(path), extract_forceplat_data=True)["data"]["platform"]
    assert len(trial.plates) == len(reference) > 0
    for plate, theirs in zip(trial.plates, reference, strict=True):
        assert plate.plate_type == 2
        assert np.allclose(plate.force_N, -theirs["force"].T, atol=1e-9)
        assert np.allclose(plate.moment_Nmm, -theirs["moment"].T, atol=1e-6)
        assert np.allclose(plate.cop_mm, theirs["center_of_pressure"].T, atol=1e-9, equal_nan=True)
        assert np.allclose(plate.corners_mm, theirs["corners"].T)
        assert theirs["unit_force"] == "N" and theirs["unit_position"] == "mm"


def _with_force_units(trial, path, unit: str):
    write_c3d(trial, path)
    c3d = ezc3d.c3d(str(path))
    units = list(c3d["parameters"]["ANALOG"]["UNITS"]["value"])
    c3d["parameters"]["ANALOG"]["UNITS"]["value"] = [unit if u == "N" else u for u in units]
    c3d.write(str(path))
    return read_trial(path)


def test_volts_that_are_newtons_are_read_as_newtons_with_a_warning(tmp_path):
    trial = read_trial(real_trial_path("PiG_Motion3_FF.c3d"))  # 74 kg subject
    volts = _with_force_units(trial, tmp_path / "volts.c3d", "V")
    assert np.allclose(volts.plates[0].force_N, trial.plates[0].force_N, atol=1e-3)
    notes = [w for w in volts.warnings if "ANALOG:UNITS says V" in w]
    assert len(notes) == 3 and all("read as newtons" in note for note in notes)
    assert "body weights" in notes[0]


def test_uncalibrated_volts_are_named(tmp_path):
    trial = read_trial(real_trial_path("PiG_Motion3_FF.c3d"))
    small = dataclasses.replace(
        trial,
        plates=tuple(
            dataclasses.replace(p, force_N=p.force_N / 500.0, moment_Nmm=p.moment_Nmm / 500.0)
            for p in trial.plates
        ),
    )
    volts = _with_force_units(small, tmp_path / "raw-volts.c3d", "mV")
    notes = [w for w in volts.warnings if "ANALOG:UNITS says mV" in w]
    assert len(notes) == 3 and all("uncalibrated volts" in note for note in notes)
