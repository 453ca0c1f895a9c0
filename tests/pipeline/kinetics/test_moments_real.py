"""Joint moments of a real trial (PiG_Motion3_FF.c3d with its static trial) against Winter's normal
gait (shared/data/normative/Winter_normal.csv: means, N·m/kg, extensor/plantarflexor positive).

Ours are in the engine's sign (Eq. 3.13: M_j turns the distal segment anticlockwise), so Winter's
sign is −ankle, +knee, −hip. The half cycle is 0–50 % of the gait cycle: the lead leg is Winter's
0–50 %, the trailing leg Winter's 50–100 %. Measured (6 Hz): lead ankle peak 1.76 N·m/kg at ~48 %
(Winter 1.69 at 46 %); correlation with Winter's curve r = 0.99 ankle, 0.86 knee, 0.86 hip (lead),
1.00, 0.82, 0.91 (trail)."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from gaitlab.pipeline.process import process_trial

from data_paths import shared_path
from gait_synth import real_path

WINTER_SIGN = {"ankle": -1.0, "knee": 1.0, "hip": -1.0}
WINTER_COLUMN = {"hip": -3, "knee": -2, "ankle": -1}


@pytest.fixture(scope="module")
def pig():
    doc = process_trial(real_path("PiG_Motion3_FF.c3d"), static_path=real_path("PiG_Calibration3_FF.c3d"))
    moments = {
        k: np.array([np.nan if v is None else v for v in vs])
        for k, vs in doc.normalised.joint_moments_Nm.items()
    }
    return doc, moments, doc.body_weight.newton / 9.81


@pytest.fixture(scope="module")
def winter():
    path = shared_path("data", "normative", "Winter_normal.csv")
    with open(path, encoding="utf-8-sig") as stream:
        rows = [r for r in csv.reader(stream) if r and r[0].strip().isdigit()]
    return np.array([[float(x) for x in r if x.strip()] for r in rows])  # (51, 10): 0–100 % by 2 %


def _winter_sign(moments, mass_kg, role, joint):
    return WINTER_SIGN[joint] * moments[f"{role}_{joint}"] / mass_kg


def test_document_carries_moments_and_their_filter(pig):
    doc, moments, _ = pig
    assert doc.filter is None  # positions and angles stay raw
    assert doc.moments_filter.cutoff_hz == 6.0
    assert set(moments) == {f"{r}_{j}" for r in ("lead", "trail") for j in ("ankle", "knee", "hip")}
    assert all(len(v) == 51 for v in moments.values())
    frames = doc.sagittal.joint_moments_Nm
    assert all(len(v) == len(doc.sagittal.time_s) for v in frames.values())
    assert all(np.isfinite(v).all() for v in moments.values())  # both feet on clean plates throughout


def test_lead_ankle_plantarflexor_peak_is_winter_like(pig):
    _, moments, mass = pig
    ankle = _winter_sign(moments, mass, "lead", "ankle")
    assert 1.2 < ankle.max() < 1.9  # measured 1.76 N·m/kg
    assert 35 <= int(np.argmax(ankle)) <= 50  # late stance (percent of the cycle)
    assert abs(ankle[:5]).max() < 0.2  # small just after contact


def test_knee_extensor_in_loading_response(pig):
    _, moments, mass = pig
    knee = _winter_sign(moments, mass, "lead", "knee")
    assert 0.2 < knee[:25].max() < 1.2 and 4 <= int(np.argmax(knee[:25])) <= 20


@pytest.mark.parametrize("role, offset, minimum_r", [("lead", 0, 0.75), ("trail", 25, 0.7)])
def test_shapes_correlate_with_winter(pig, winter, role, offset, minimum_r):
    _, moments, mass = pig
    for joint in ("ankle", "knee", "hip"):
        ours = _winter_sign(moments, mass, role, joint)[::2]  # 0 … 50 % by 2 %
        theirs = winter[offset : offset + 26, WINTER_COLUMN[joint]]
        r = np.corrcoef(ours, theirs)[0, 1]
        assert r > minimum_r, (role, joint, r)
        assert np.sqrt(np.mean((ours - theirs) ** 2)) < 0.35, (role, joint)


def test_swing_leg_moments_are_small(pig):
    doc, moments, mass = pig
    toe_off_pct = 50.0 * (doc.cycle.toe_off_s - doc.cycle.start_s) / (doc.cycle.end_s - doc.cycle.start_s)
    swing = slice(int(np.ceil(toe_off_pct)) + 3, 48)
    for joint in ("ankle", "knee", "hip"):
        assert np.abs(moments[f"trail_{joint}"][swing]).max() / mass < 0.45, joint
    assert np.abs(moments["trail_ankle"][swing]).max() / mass < 0.05  # a light foot
