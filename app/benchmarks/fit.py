"""`gaitlab bench fit`: Sum and Continuous fits of the shipped real trial (PiG_Motion3_FF.c3d + static).

Figures:
- median wall time of the whole `fit_subject` (RUNS runs; includes processing the trial) for the Sum
  and the Continuous model, against the issue's goals (1 s, 3 s) and — when GAITLAB_BENCH_BASELINE
  names another checkout (today's code before a change) — against that checkout's median fitting
  the same subject in the same run, its fits interleaved with these (`_fit_baseline`);
- each fit's least-squares cost vs the best of a 20-start run (the data start plus 19 seeded
  perturbed starts; for the Continuous model the best converged start), goal ≤ 1.02×, and vs the
  baseline's cost;
- the Continuous fit's mean joint-centre discontinuity vs the thesis's Table 6.3 mean (goal 5× below).
The first fit of a fresh machine also compiles the fit's equations (`gaitlab.pipeline.fit.compiled`,
cached): a warm-up fit runs before the timed ones, and its time is a figure of its own.
"""

from __future__ import annotations

import statistics
import time
from pathlib import Path
from typing import Any

from gaitlab.app.benchmarks._fit_baseline import BaselineFitter, baseline_folder
from gaitlab.pipeline.documents.fit import subject_document
from gaitlab.pipeline.dynamics.chain_model import Segment
from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.fit import continuous_model, solution, subject_fit, sum_model
from gaitlab.pipeline.fit.report import mean_discontinuities
from gaitlab.pipeline.fit.subject_fit import fit_subject
from gaitlab.pipeline.fit.targets import Targets
from gaitlab.pipeline.process_subject import process_subject

DATA = Path(__file__).resolve().parents[2] / "tests" / "data"
RUNS = 3
STARTS = 20


def _subject() -> dict[str, Any]:
    motion, static = DATA / "PiG_Motion3_FF.c3d", DATA / "PiG_Calibration3_FF.c3d"
    if not motion.exists() or not static.exists():
        raise GaitlabError(f"the benchmark trial is missing ({motion}); run from a full checkout")
    return {
        "schema": "gaitlab.subject.v1",
        "id": "bench-pig3",
        "height_m": 1.76,
        "mass_kg": 74.0,
        "static": str(static),
        "trials": [str(motion)],
    }


def _prepared(
    subject: dict[str, Any],
) -> tuple[Targets, dict[str, Segment], float, sum_model.FitSettings]:
    """(targets, segments, hip→HAT-CM m, settings) as `fit_subject` builds them."""
    subj = subject_document(subject)
    _, t, segs, hat_m, _ = subject_fit.prepare(subj, process_subject(subj))
    return t, segs, hat_m, sum_model.FitSettings(body_weight_N=subj.mass_kg * solution.G)


def _yardstick(subject: dict[str, Any]) -> tuple[float, float]:
    """Sum model: (best least-squares cost over STARTS starts per stage, wall s)."""
    t0 = time.perf_counter()
    t, segs, hat, cfg = _prepared(subject)
    total = 0.0
    for build in (sum_model.ds_stage, sum_model.ss_stage):
        stage = build(t, segs, hat, cfg)
        costs = [sum_model.fit_stage(stage, t, cfg).objective]
        costs += [
            sum_model.fit_stage(stage, t, cfg, start_scale=1.0, seed=k).objective for k in range(1, STARTS)
        ]
        total += min(costs)
    return total, time.perf_counter() - t0


def _continuous_yardstick(subject: dict[str, Any]) -> tuple[float, float]:
    """Continuous model: (best least-squares cost of STARTS starts that converge, wall s). The
    Continuous NLP has equality constraints (periodicity, GRF at the events): an unconverged start's
    objective is not a feasible cost, so only converged starts count."""
    t0 = time.perf_counter()
    t, segs, hat, cfg = _prepared(subject)
    stage = continuous_model.continuous_stage(t, segs, hat, cfg)
    results = [
        continuous_model.fit_continuous(t, segs, hat, cfg, stage, start_scale=1.0 if k else 0.0, seed=k)[1]
        for k in range(STARTS)
    ]
    costs = [r.objective for r in results if r.success]
    return (min(costs) if costs else float("nan")), time.perf_counter() - t0


def _mean_disc(doc: dict[str, Any]) -> float:
    return float(mean_discontinuities(doc["discontinuities"])["joint_centre_mm"])


def _fit_files(subject: dict[str, Any], model: str = "sum") -> dict[str, Any]:
    """`gaitlab fit`'s work: process the subject's trials, fit (the JSON document)."""
    subj = subject_document(subject)
    return fit_subject(subj, process_subject(subj), model=model).model_dump(by_alias=True, mode="json")


def _timed_fits(subject: dict[str, Any], model: str, baseline: BaselineFitter | None) -> dict[str, Any]:
    """RUNS fits of `model` by this checkout, interleaved with the baseline's: walls, last doc, costs."""
    ours, theirs, docs, base_cost = [], [], [], None
    for _ in range(RUNS):
        t0 = time.perf_counter()
        docs.append(_fit_files(subject, model))
        ours.append(time.perf_counter() - t0)
        if baseline is not None:
            answer = baseline.fit(subject, model)
            theirs.append(answer["wall_s"])
            base_cost = answer["cost"]
    doc = docs[-1]
    return {
        "wall": statistics.median(ours),
        "doc": doc,
        "cost": doc["cost"]["objective_least_squares"],
        "base_wall": statistics.median(theirs) if theirs else None,
        "base_cost": base_cost,
    }


def _figures(
    label: str, goal_s: float, fits: dict[str, Any], best: float, yard_wall: float, what: str
) -> list[dict[str, Any]]:
    out = [
        {
            "name": f"{label} fit wall time (median of {RUNS})",
            "value": fits["wall"],
            "unit": "s",
            "baseline_name": "issue goal",
            "baseline_value": goal_s,
            "ratio": fits["wall"] / goal_s,
            "goal": "<= 1",
        },
        {
            "name": f"{label} fit cost (least squares)",
            "value": fits["cost"],
            "unit": "SD²",
            "baseline_name": f"{what} of {STARTS}-start run ({yard_wall:.0f} s)",
            "baseline_value": best,
            "ratio": fits["cost"] / best if best > 0 else None,
            "goal": "<= 1.02",
        },
    ]
    if fits["base_wall"] is not None:
        out += [
            {
                "name": f"{label} fit wall time (median of {RUNS})",
                "value": fits["wall"],
                "unit": "s",
                "baseline_name": "baseline checkout, same run, interleaved",
                "baseline_value": fits["base_wall"],
                "ratio": fits["wall"] / fits["base_wall"],
                "goal": "<= 0.2",
            },
            {
                "name": f"{label} fit cost (least squares)",
                "value": fits["cost"],
                "unit": "SD²",
                "baseline_name": "baseline checkout's cost",
                "baseline_value": fits["base_cost"],
                "ratio": fits["cost"] / fits["base_cost"],
                "goal": "<= 1",
            },
        ]
    return out


def run() -> list[dict[str, Any]]:
    subject = _subject()
    t0 = time.perf_counter()
    _fit_files(subject)  # warm-up: compiles the equations on a fresh machine
    warm = time.perf_counter() - t0
    folder = baseline_folder()
    baseline = BaselineFitter(folder) if folder is not None else None
    try:
        if baseline is not None:
            baseline.fit(subject, "sum")  # its own warm-up (numba's cache, imports)
        sums = _timed_fits(subject, "sum", baseline)
        conts = _timed_fits(subject, "continuous", baseline)
    finally:
        if baseline is not None:
            baseline.close()
    best, yard_wall = _yardstick(subject)
    cont_best, cont_yard_wall = _continuous_yardstick(subject)
    disc = _mean_disc(conts["doc"])
    return [
        *_figures("sum", 1.0, sums, best, yard_wall, "best"),
        *_figures("continuous", 3.0, conts, cont_best, cont_yard_wall, "best converged"),
        {
            "name": "continuous mean joint-centre discontinuity",
            "value": disc,
            "unit": "mm",
            "baseline_name": "thesis Table 6.3 mean",
            "baseline_value": 16.57,
            "ratio": disc / 16.57,
            "goal": "<= 0.2",
        },
        {
            "name": "first sum fit (warm-up; compiles the equations on a fresh machine)",
            "value": warm,
            "unit": "s",
            "baseline_name": "sum fit median",
            "baseline_value": sums["wall"],
            "ratio": warm / sums["wall"],
            "goal": "informative",
        },
        {
            "name": "20-start run wall time",
            "value": yard_wall,
            "unit": "s",
            "baseline_name": "sum fit median",
            "baseline_value": sums["wall"],
            "ratio": yard_wall / sums["wall"],
            "goal": "about 20",
        },
    ]
