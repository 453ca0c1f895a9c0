"""Continuous model on the real trial: one optimisation, periodic by constraint, small discontinuities."""
from __future__ import annotations

import numpy as np
import pytest

from pipeline.fit import cohort, fit_subject, solution
from tests.conftest import real_trial_path


@pytest.mark.slow
def test_continuous_fit_is_periodic_and_reproducible():
    subject = {"schema": "gaitlab.subject.v1", "id": "pig3", "height_m": 1.76, "mass_kg": 74.0,
               "static": str(real_trial_path("PiG_Calibration3_FF.c3d")),
               "trials": [str(real_trial_path("PiG_Motion3_FF.c3d"))]}
    doc = fit_subject(subject, model="continuous")
    assert doc["model"] == "continuous" and doc["optimiser"][0]["success"]
    assert [p["name"] for p in doc["phases"]][-2:] == ["ss_foot_flat", "ss_heel_rise"]
    disc = doc["discontinuities"]
    # toe-off: single support starts from double support's terminal state (to the shooting tolerance)
    for seg in ("tibia", "femur"):
        assert disc["segment_angles_deg"][seg][0] < 0.01 and disc["segment_angles_deg"][seg][2] < 0.01
    # foot contact: the mirrored state is a constraint
    for seg in ("tibia", "femur", "hat"):
        assert disc["segment_angles_deg"][seg][1] < 1.0 and disc["segment_angles_deg"][seg][3] < 1.0
    # Table 6.3 mean joint-centre discontinuity 16.57 mm: at least 5× smaller
    assert cohort.table_6_3([{"fit": doc}])[0]["joint_centre_mm"] < 16.57 / 5
    # trailing vertical GRF ≥ 0 throughout DS and ~0 at the switch
    ds = [i for i, p in enumerate(doc["predicted"]["phase"]) if p.startswith("ds")]
    fy = np.array(doc["predicted"]["grf_percent_bw"]["trail"]["y"])[ds]
    assert fy.min() > -0.5 and abs(fy[-1]) < 0.5
    again = solution.resimulate(doc["solution"], 74.0)
    assert again["segment_angles_deg"] == doc["predicted"]["segment_angles_deg"]
