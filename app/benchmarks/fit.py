"""`gaitlab bench fit`: Sum-model fit of the shipped real trial (PiG_Motion3_FF.c3d + static).

Figures:
- median wall time of the whole `fit_subject` (3 runs; includes processing the trial) vs the
  issue's 10 s goal;
- the fit's least-squares cost vs the best cost of a 20-start run (the data start plus 19 seeded
  perturbed starts per stage, given about 20× the time): the quality yardstick, goal ≤ 1.05×;
- one Continuous fit's wall time vs the 30 s goal and its mean joint-centre discontinuity vs the
  thesis's Table 6.3 mean (goal: 5× below).
"""
from __future__ import annotations

import statistics
import time
from pathlib import Path

from pipeline.errors import GaitlabError

DATA = Path(__file__).resolve().parents[2] / "tests" / "data"
RUNS = 3
STARTS = 20


def _subject() -> dict:
    motion, static = DATA / "PiG_Motion3_FF.c3d", DATA / "PiG_Calibration3_FF.c3d"
    if not motion.exists() or not static.exists():
        raise GaitlabError(f"the benchmark trial is missing ({motion}); run from a full checkout")
    return {"schema": "gaitlab.subject.v1", "id": "bench-pig3", "height_m": 1.76, "mass_kg": 74.0,
            "static": str(static), "trials": [str(motion)]}


def _yardstick(subject: dict) -> tuple[float, float]:
    """(best least-squares cost over STARTS starts per stage, wall s)."""
    from pipeline.anthropometry import segment_parameters
    from pipeline.fit import sum_model, targets as tg
    from pipeline.fit.subject_fit import _median_length_m, _process, lengths_from_trial
    t0 = time.perf_counter()
    doc = _process(subject, subject["trials"][0])
    t = tg.from_documents(doc)
    segs = segment_parameters(subject["height_m"], subject["mass_kg"], lengths_from_trial(doc))
    cfg = sum_model.FitSettings(body_weight_N=subject["mass_kg"] * 9.81)
    hat = _median_length_m(doc, "hat_cm", "hip")
    total = 0.0
    for build in (sum_model.ds_stage, sum_model.ss_stage):
        stage = build(t, segs, hat, cfg)
        costs = [sum_model.fit_stage(stage, t, cfg).objective]
        costs += [sum_model.fit_stage(stage, t, cfg, start_scale=1.0, seed=k).objective for k in range(1, STARTS)]
        total += min(costs)
    return total, time.perf_counter() - t0


def _mean_disc(doc: dict) -> float:
    from pipeline.fit.cohort import table_6_3
    return float(table_6_3([{"fit": doc}])[0]["joint_centre_mm"])


def run() -> list[dict]:
    from pipeline.fit import fit_subject
    subject = _subject()
    walls, cost = [], None
    for _ in range(RUNS):
        t0 = time.perf_counter()
        doc = fit_subject(subject)
        walls.append(time.perf_counter() - t0)
        cost = doc["cost"]["objective_least_squares"]
    median = statistics.median(walls)
    best, yard_wall = _yardstick(subject)
    t0 = time.perf_counter()
    cont = fit_subject(subject, model="continuous")
    cont_wall = time.perf_counter() - t0
    return [
        {"name": "continuous fit wall time (1 run)", "value": cont_wall, "unit": "s",
         "baseline_name": "issue goal", "baseline_value": 30.0, "ratio": cont_wall / 30.0, "goal": "<= 1"},
        {"name": "continuous mean joint-centre discontinuity", "value": _mean_disc(cont), "unit": "mm",
         "baseline_name": "thesis Table 6.3 mean", "baseline_value": 16.57,
         "ratio": _mean_disc(cont) / 16.57, "goal": "<= 0.2"},
        {"name": "sum fit wall time (median of 3)", "value": median, "unit": "s",
         "baseline_name": "issue goal", "baseline_value": 10.0, "ratio": median / 10.0, "goal": "<= 1"},
        {"name": "sum fit cost (least squares)", "value": cost, "unit": "SD²",
         "baseline_name": f"best of {STARTS}-start run ({yard_wall:.0f} s)", "baseline_value": best,
         "ratio": cost / best if best > 0 else None, "goal": "<= 1.05"},
        {"name": "20-start run wall time", "value": yard_wall, "unit": "s",
         "baseline_name": "sum fit median", "baseline_value": median, "ratio": yard_wall / median,
         "goal": "about 20"},
    ]
