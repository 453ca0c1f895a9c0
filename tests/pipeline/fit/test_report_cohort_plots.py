"""Reports, cohort tables and plots on small hand-made fit documents (fast, no optimiser)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from gaitlab.pipeline.documents.fit import FitDocument
from gaitlab.pipeline.fit import cohort, report
from gaitlab.pipeline.testing import plots


def tiny_fit(offset=1.0, subject="s1"):
    """A 6-frame fit: DS frames 0–2, SS frames 2–5 (toe-off twice), prediction = mean + offset."""
    t = [0.0, 0.05, 0.1, 0.1, 0.2, 0.3]
    phase = ["ds", "ds", "ds", "ss_foot_flat", "ss_heel_rise", "ss_heel_rise"]
    names = ["lead_met", "lead_ankle", "lead_knee", "hip", "trail_knee", "trail_ankle", "trail_met", "hat_cm"]
    segs = ["lead_foot", "lead_tibia", "lead_femur", "hat", "trail_femur", "trail_tibia", "trail_foot"]
    joints = ["lead_ankle", "lead_knee", "lead_hip", "trail_hip", "trail_knee", "trail_ankle"]
    rng = np.random.default_rng(1)
    mean_jc = {n: rng.normal(0, 100, (6, 2)) for n in names}
    pred = {
        "time_s": t,
        "phase": phase,
        "joint_centres_mm": {n: (mean_jc[n] + offset).tolist() for n in names},
        "segment_angles_deg": {s: (np.arange(6.0) + offset).tolist() for s in segs},
        "moments_Nm": {j: (np.arange(6.0) * 2 + offset).tolist() for j in joints},
        "grf_percent_bw": {
            s: {"x": (np.ones(6) * offset).tolist(), "y": (np.arange(6.0) + offset).tolist()}
            for s in ("lead", "trail")
        },
    }
    exp = {
        "joint_centres_mm": {
            n: {"mean": mean_jc[n].tolist(), "sd": np.full((6, 2), 2.0).tolist()} for n in names
        },
        "segment_angles_deg": {s: {"mean": np.arange(6.0).tolist(), "sd": [0.8] * 6} for s in segs},
        "moments_Nm": {j: {"mean": (np.arange(6.0) * 2).tolist(), "sd": [5.0] * 6} for j in joints},
        "grf_percent_bw": {
            s: {
                "x": {"mean": [0.0] * 6, "sd": [1.0] * 6},
                "y": {"mean": np.arange(6.0).tolist(), "sd": [1.0] * 6},
            }
            for s in ("lead", "trail")
        },
    }
    rms = report.rms(pred, exp)
    return {
        "schema": "gaitlab.fit.v1",
        "model": "sum",
        "subject_id": subject,
        "predicted": pred,
        "trial_sha256": "0" * 64,
        "code_version": "test",
        "target": {},
        "timing": {},
        "solution": {},
        "cost": {"total": 0.0, "terms": {}},
        "experimental": exp,
        "rms": rms,
        "discontinuities": report.discontinuities(pred),
        "summary": report.summary(rms),
        "phases": [
            {"name": "ds", "start_s": 0, "end_s": 0.1},
            {"name": "ss_foot_flat", "start_s": 0.1, "end_s": 0.3},
        ],
    }


def test_rms_of_a_constant_offset_is_the_offset():
    doc = tiny_fit(offset=1.5)
    assert doc["rms"]["joint_centres_mm"]["knee"]["lead_stance"]["x"] == pytest.approx(1.5)
    assert doc["rms"]["segment_angles_deg"]["femur"]["trail_swing"] == pytest.approx(1.5)
    assert doc["summary"] == pytest.approx(
        {"segment_angle_deg": 1.5, "joint_centre_mm": 1.5, "moment_Nm": 1.5, "grf_percent_bw": 1.5}
    )


def test_within_sd_fractions():
    doc = tiny_fit(offset=1.5)  # 1.5 / 2 mm SD → inside ±1 SD; 1.5 / 0.8° → outside 1, inside 2
    f = report.within_sd_fractions(doc["predicted"], doc["experimental"])
    assert f["joint_centres_mm.lead_knee.x"] == {"within_1sd": 1.0, "within_2sd": 1.0}
    assert f["segment_angles_deg.lead_tibia"] == {"within_1sd": 0.0, "within_2sd": 1.0}


def test_discontinuities_follow_one_limb_through_the_cycle():
    doc = tiny_fit(offset=0.0)
    pred = doc["predicted"]
    pred["segment_angles_deg"]["lead_tibia"][3] += 4.0  # jump at toe-off of the lead limb
    pred["segment_angles_deg"]["trail_tibia"][3] -= 2.0  # and of the trailing limb
    d = report.discontinuities(pred)
    tib = d["segment_angles_deg"]["tibia"]
    assert tib[0] == pytest.approx(abs(2.0 - 7.0))  # TO1: lead DS end (2) vs SS start (3+4)
    assert tib[2] == pytest.approx(abs(2.0 - 1.0))  # TO2: trail DS end (2) vs SS start (3-2)
    assert tib[1] == pytest.approx(abs(5.0 - 0.0))  # FC1: lead at SS end vs trail at DS start


def test_cohort_tables_and_correlations_match_scipy():
    entries = [
        cohort.CohortEntry(FitDocument.model_validate(tiny_fit(offset=o, subject=f"s{i}")), h, m)
        for i, (o, h, m) in enumerate([(1.0, 1.6, 60), (2.0, 1.7, 75), (1.5, 1.8, 70), (3.0, 1.9, 90)])
    ]
    rep = cohort.cohort_report(entries)
    assert [r["subject_id"] for r in rep["table_6_1"]] == ["s0", "s1", "s2", "s3"]
    row = next(
        r for r in rep["table_6_5"] if r["error"] == "joint_centre_mm" and r["characteristic"] == "height_m"
    )
    r, p = stats.pearsonr([1.6, 1.7, 1.8, 1.9], [1.0, 2.0, 1.5, 3.0])
    assert row["pearson_r"] == pytest.approx(r) and row["pearson_p"] == pytest.approx(p)
    assert rep["best_worst"]["segment_angle_deg"] == {"best": "s0", "worst": "s3"}
    assert rep["table_6_2"]["segment_angles_deg"]["foot"]["lead_stance"] == pytest.approx(
        np.mean([1, 2, 1.5, 3])
    )
    assert rep["table_6_1_means"]["segment_angle_deg"] == pytest.approx(np.mean([1, 2, 1.5, 3]))
    points = rep["figures_6_15_6_17"]["mass_kg"]["moment_Nm"]
    assert [p["x"] for p in points] == [60, 75, 70, 90]
    assert [p["error"] for p in points] == pytest.approx([1.0, 2.0, 1.5, 3.0])
    cycle = rep["figures_6_15_6_17"]["gait_cycle_s"]["grf_percent_bw"][0]["x"]
    assert cycle == pytest.approx(0.6)  # twice the 0.3 s half cycle


@pytest.mark.parametrize("fmt,magic", [("png", b"\x89PNG"), ("svg", b"<?xml")])
def test_plots_render(fmt, magic):
    data = plots.render(tiny_fit(), "segment_angles_deg", fmt)
    assert data.startswith(magic) and len(data) > 1000
