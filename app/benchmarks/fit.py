"""`gaitlab bench fit`: Sum-model fit of the shipped real trial (PiG_Motion3_FF.c3d + static).

Figures:
- median wall time of the whole `fit_subject` (3 runs; includes processing the trial) vs the
  issue's 10 s goal;
- the fit's least-squares cost vs the best cost of a 20-start run (the data start plus 19 seeded
  perturbed starts per stage, given about 20× the time): the quality yardstick, goal ≤ 1.05×;
- the Continuous fit's median wall time (3 runs) vs the 30 s goal, its cost vs the best converged
  cost of a 20-start run, and its mean joint-centre discontinuity vs the thesis's Table 6.3 mean
  (goal: 5× below).
"""
from __future__ import annotations

import statistics
import time
from pathlib import Path

from gaitlab.pipeline.errors import GaitlabError

DATA = Path(__file__).resolve().parents[2] / "tests" / "data"
RUNS = 3
STARTS = 20


def _subject() -> dict:
    motion, static = DATA / "PiG_Motion3_FF.c3d", DATA / "PiG_Calibration3_FF.c3d"
    if not motion.exists() or not static.exists():
        raise GaitlabError(f"the benchmark trial is missing ({motion}); run from a full checkout")
    return {"schema": "gaitlab.subject.v1", "id": "bench-pig3", "height_m": 1.76, "mass_kg": 74.0,
            "static": str(static), "trials": [str(motion)]}


def _prepared(subject: dict):
    """(targets, segments, hip→HAT-CM m, settings) as `fit_subject` builds them."""
    from gaitlab.pipeline.fit import solution, subject_fit, sum_model
    from gaitlab.pipeline.documents.fit import subject_document
    from gaitlab.pipeline.process_subject import process_subject
    subj = subject_document(subject)
    _, t, segs, hat_m, _ = subject_fit.prepare(subj, process_subject(subj))
    return t, segs, hat_m, sum_model.FitSettings(body_weight_N=subj.mass_kg * solution.G)


def _yardstick(subject: dict) -> tuple[float, float]:
    """Sum model: (best least-squares cost over STARTS starts per stage, wall s)."""
    from gaitlab.pipeline.fit import sum_model
    t0 = time.perf_counter()
    t, segs, hat, cfg = _prepared(subject)
    total = 0.0
    for build in (sum_model.ds_stage, sum_model.ss_stage):
        stage = build(t, segs, hat, cfg)
        costs = [sum_model.fit_stage(stage, t, cfg).objective]
        costs += [sum_model.fit_stage(stage, t, cfg, start_scale=1.0, seed=k).objective for k in range(1, STARTS)]
        total += min(costs)
    return total, time.perf_counter() - t0


def _continuous_yardstick(subject: dict) -> tuple[float, float]:
    """Continuous model: (best least-squares cost of STARTS starts that converge, wall s). The
    Continuous NLP has equality constraints (periodicity, GRF at the events): an unconverged start's
    objective is not a feasible cost, so only converged starts count."""
    from gaitlab.pipeline.fit import continuous_model
    t0 = time.perf_counter()
    t, segs, hat, cfg = _prepared(subject)
    stage = continuous_model.continuous_stage(t, segs, hat, cfg)
    results = [continuous_model.fit_continuous(t, segs, hat, cfg, stage, start_scale=1.0 if k else 0.0, seed=k)[1]
               for k in range(STARTS)]
    costs = [r.objective for r in results if r.success]
    return (min(costs) if costs else float("nan")), time.perf_counter() - t0


def _mean_disc(doc: dict) -> float:
    from gaitlab.pipeline.fit.report import mean_discontinuities
    return float(mean_discontinuities(doc["discontinuities"])["joint_centre_mm"])


def _fit_files(subject: dict, model: str = "sum") -> dict:
    """`gaitlab fit`'s work: process the subject's trials, fit (the JSON document)."""
    from gaitlab.pipeline.documents.fit import subject_document
    from gaitlab.pipeline.fit import fit_subject
    from gaitlab.pipeline.process_subject import process_subject
    subj = subject_document(subject)
    return fit_subject(subj, process_subject(subj), model=model).model_dump(by_alias=True, mode="json")


def run() -> list[dict]:
    subject = _subject()
    walls, cost = [], None
    for _ in range(RUNS):
        t0 = time.perf_counter()
        doc = _fit_files(subject)
        walls.append(time.perf_counter() - t0)
        cost = doc["cost"]["objective_least_squares"]
    median = statistics.median(walls)
    best, yard_wall = _yardstick(subject)
    cont_walls = []
    for _ in range(RUNS):
        t0 = time.perf_counter()
        cont = _fit_files(subject, model="continuous")
        cont_walls.append(time.perf_counter() - t0)
    cont_wall, cont_cost = statistics.median(cont_walls), cont["cost"]["objective_least_squares"]
    cont_best, cont_yard_wall = _continuous_yardstick(subject)
    return [
        {"name": "continuous fit wall time (median of 3)", "value": cont_wall, "unit": "s",
         "baseline_name": "issue goal", "baseline_value": 30.0, "ratio": cont_wall / 30.0, "goal": "<= 1"},
        {"name": "continuous fit cost (least squares)", "value": cont_cost, "unit": "SD²",
         "baseline_name": f"best converged of {STARTS}-start run ({cont_yard_wall:.0f} s)",
         "baseline_value": cont_best, "ratio": cont_cost / cont_best if cont_best > 0 else None,
         "goal": "<= 1.05"},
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
