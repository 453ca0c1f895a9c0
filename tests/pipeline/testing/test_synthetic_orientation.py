"""The fit through the trial pipeline on a synthetic C3D: the same answer in any lab orientation."""

from __future__ import annotations

import pytest
from fit_helpers import fit_files

from gaitlab.pipeline.testing import synthetic_trial


def _fit(tmp_path, vertical, progression):
    s = synthetic_trial.make_synthetic_trial(vertical, progression)
    path = tmp_path / f"synth_{vertical[1]}{progression[1]}.c3d"
    synthetic_trial.write_synthetic_c3d(s, path)
    return fit_files(
        {
            "schema": "gaitlab.subject.v1",
            "id": "syn",
            "height_m": s.spec.height_mm / 1000,
            "mass_kg": s.spec.mass_kg,
            "trials": [str(path)],
        }
    )


def test_fit_does_not_depend_on_the_lab_orientation(tmp_path):
    a, b = _fit(tmp_path, "+z", "+x"), _fit(tmp_path, "+y", "-x")
    assert a["summary"] == pytest.approx(b["summary"], rel=1e-4)
    # the synthetic stance foot never rises: single support is all foot flat
    assert [p["name"] for p in a["phases"]][-1] == "ss_foot_flat"
    assert a["summary"]["joint_centre_mm"] < 10.0 and a["summary"]["segment_angle_deg"] < 2.0
