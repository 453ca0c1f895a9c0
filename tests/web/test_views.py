"""The numbers the pages show: cohort statistics reproduce thesis Table 6.5, fit tables follow the
document, SD fractions and temporal-spatial values agree with independent computations."""

from __future__ import annotations

import numpy as np
import pytest

from gaitlab.app.web import cohort_view, fit_view, trial_view
from gaitlab.pipeline.fit.cohort import GROUPS
from tests.web import seed

# thesis Table A.2 (height m, mass kg, half-cycle "Total time" s) and Table 6.1 (mean RMS per group)
HEIGHT = [1.8, 1.77, 1.76, 1.63, 1.62, 1.64, 1.69, 1.83, 1.8, 1.82]
MASS = [80, 70, 63, 57.5, 65, 55, 64, 72, 86, 76]
HALF_CYCLE = [0.53, 0.49, 0.53, 0.46, 0.45, 0.49, 0.54, 0.51, 0.52, 0.55]
TABLE_6_1 = [
    (1.86, 13.07, 18.64, 3.64),
    (1.33, 9.30, 20.82, 2.91),
    (3.09, 20.97, 12.97, 3.10),
    (3.51, 21.85, 13.95, 3.36),
    (1.63, 9.33, 14.79, 2.08),
    (4.23, 19.79, 10.03, 5.07),
    (2.75, 21.67, 12.06, 2.90),
    (1.71, 13.79, 18.56, 2.55),
    (2.74, 28.29, 17.99, 2.11),
    (3.49, 15.51, 21.05, 3.56),
]
# thesis Table 6.5: (Pearson r, p, Spearman r, p) per characteristic, per group
TABLE_6_5 = {
    "Height": [
        (-0.31, 0.38, -0.22, 0.54),
        (-0.05, 0.89, -0.11, 0.76),
        (0.76, 0.01, 0.67, 0.03),
        (-0.21, 0.56, 0.04, 0.92),
    ],
    "Mass": [
        (-0.43, 0.22, -0.52, 0.13),
        (0.02, 0.96, -0.18, 0.63),
        (0.77, 0.01, 0.77, 0.01),
        (-0.45, 0.19, -0.28, 0.43),
    ],
    "Gait cycle time": [
        (0.15, 0.68, 0.21, 0.55),
        (0.28, 0.43, 0.23, 0.52),
        (0.26, 0.48, 0.21, 0.57),
        (0.10, 0.78, 0.25, 0.49),
    ],
}


def test_cohort_correlations_reproduce_thesis_table_6_5():
    rows = [
        {
            "code": str(i + 1),
            "height_m": HEIGHT[i],
            "mass_kg": MASS[i],
            "gait_cycle_s": 2 * HALF_CYCLE[i],
            "rms": dict(zip(GROUPS, TABLE_6_1[i], strict=True)),
        }
        for i in range(10)
    ]
    for block in cohort_view.correlations(rows):
        for key, expected in zip(GROUPS, TABLE_6_5[block["label"]], strict=True):
            got = block["stats"][key]
            values = (got["pearson_r"], got["pearson_p"], got["spearman_rho"], got["spearman_p"])
            assert values == pytest.approx(expected, abs=0.011), (block["label"], key)
        assert len(block["charts"]) == 4 and all("<circle" in svg for svg in block["charts"])
    means = cohort_view.means([{**r, "disc": r["rms"]} for r in rows])["rms"]
    assert [round(means[k], 2) for k in GROUPS] == [2.63, 17.36, 16.09, 3.13]  # Table 6.1 "Mean"


def test_correlations_need_three_subjects():
    rows = [
        {
            "code": "a",
            "height_m": 1.7,
            "mass_kg": 70,
            "gait_cycle_s": 1.0,
            "rms": dict.fromkeys(GROUPS, 1.0),
        }
    ] * 2
    assert all(b["stats"][k]["pearson_r"] is None for b in cohort_view.correlations(rows) for k in GROUPS)


@pytest.fixture(scope="module")
def pig():
    return seed.processed("PiG_Motion3_FF.c3d", "PiG_Calibration3_FF.c3d")


def test_temporal_spatial_from_the_trial_events(pig):
    ts = trial_view.temporal_spatial(pig)
    cycle = pig["cycle"]
    assert ts["gait_cycle_s"] == pytest.approx(2 * (cycle["end_s"] - cycle["start_s"]))
    assert ts["double_support_s"] == pytest.approx(cycle["toe_off_s"] - cycle["start_s"])
    assert 0.08 < ts["double_support_s"] / ts["gait_cycle_s"] < 0.16  # ~10–12 % of a cycle (Winter)
    assert 0.8 < ts["speed_m_s"] < 1.6 and 90 < ts["cadence_steps_min"] < 130
    # speed independently: pelvis (mid hip) travel between the first and last window frames
    hip = np.array(pig["sagittal"]["joint_centres_mm"]["hip"])
    t = np.array(pig["sagittal"]["time_s"])
    assert ts["speed_m_s"] == pytest.approx(np.polyfit(t, hip[:, 0], 1)[0] / 1000, rel=0.08)


def test_trial_charts_show_every_channel_over_bands(pig):
    from gaitlab.pipeline.normative.sets import read_winter_biomac

    charts = trial_view.trial_charts(pig, [pig, pig], read_winter_biomac())
    keys = [c["key"] for c in charts]
    assert len(keys) == 6 + 4 + 6 and "joint:lead:knee_flexion_deg" in keys
    assert "segment:hat" not in keys  # the trunk is assumed upright: not drawn as a measurement
    hip = next(c for c in charts if c["key"] == "joint:lead:hip_flexion_deg")["svg"]
    assert "thigh against the vertical" in hip and "trunk" not in hip
    knee = next(c for c in charts if c["key"] == "joint:trail:knee_flexion_deg")["svg"]
    assert "normal-band" in knee and "TO trail" in knee and "flexion +" in knee


def test_fit_tables_follow_the_document(pig):
    fit = seed.fit_like(pig)
    rows = fit_view.rms_table(fit)
    assert [(r["name"], r["axis"]) for r in rows][:4] == [
        ("met", "x"),
        ("met", "y"),
        ("ankle", "x"),
        ("ankle", "y"),
    ]
    knee_y = next(r for r in rows if r["name"] == "knee" and r["axis"] == "y")
    assert knee_y["lead_stance"] == fit["rms"]["joint_centres_mm"]["knee"]["lead_stance"]["y"]
    events, disc = fit_view.discontinuity_table(fit)
    assert events == ["TO1", "FC1", "TO2", "FC2"]
    hip = next(r for r in disc if r["group"] == "Joint moments" and r["name"] == "hip")
    assert hip["values"] == fit["discontinuities"]["moments_Nm"]["hip"]
    assert hip["mean"] == pytest.approx(np.mean(hip["values"]))


def test_sd_fractions_agree_with_a_direct_count(pig):
    fit = seed.fit_like(pig, offset=2.0)
    rows = {(r["group"], r["channel"]): r for r in fit_view.sd_fractions(fit)}
    pred = np.array(fit["predicted"]["segment_angles_deg"]["lead_tibia"])
    mean = np.array(fit["experimental"]["segment_angles_deg"]["lead_tibia"]["mean"])
    sd = np.array(fit["experimental"]["segment_angles_deg"]["lead_tibia"]["sd"])
    direct = np.mean(np.abs(pred - mean) <= sd)
    assert rows[("Segment angles", "lead_tibia")]["within_1sd"] == pytest.approx(direct)
    assert 0 < direct < 1  # a 4° sine offset over a 3° SD leaves part of the fit outside 1 SD
    assert rows[("Segment angles", "lead_tibia")]["within_2sd"] == 1.0
    frames = fit_view.stick_frames(fit, 5)
    assert len(frames) == 5 and frames[0]["time_s"] == pytest.approx(pig["sagittal"]["time_s"][0])


def test_fit_moments_are_drawn_over_their_experimental_band(pig):
    """A fit document's experimental moments (the trial's own inverse dynamics, mean ± SD) get a
    band like every other channel, under the reporting sign's label."""
    fit = seed.fit_like(pig)
    moments = pig["sagittal"]["joint_moments_Nm"]
    fit["predicted"]["moments_Nm"] = {
        k: [0.0 if v is None else v + 5.0 for v in vs] for k, vs in moments.items()
    }
    fit["experimental"]["moments_Nm"] = {k: {"mean": vs, "sd": [15.0] * len(vs)} for k, vs in moments.items()}
    charts = {c["id"]: c["svg"] for c in fit_view.fit_charts(fit)}
    ankle = charts["fit-moments-Nm-lead-ankle"]
    assert "experimental-band" in ankle and "experimental mean" in ankle
    assert "on the distal segment, anticlockwise +" in ankle


def test_the_fits_hat_angle_is_drawn_as_an_assumption(pig):
    from gaitlab.app.web import fit_view
    from tests.web import seed

    charts = {c["id"]: c["svg"] for c in fit_view.fit_charts(seed.fit_like(pig))}
    hat = next(svg for key, svg in charts.items() if key.startswith("fit-segment-angles-deg-hat"))
    assert "assumed upright (no trunk markers), not measured" in hat and "experimental mean ±1 SD" not in hat
    knee = next(svg for key, svg in charts.items() if "segment-angles" in key and "tibia" in key)
    assert "experimental mean ±1 SD" in knee and "% gait cycle" in knee
