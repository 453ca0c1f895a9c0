"""When a fit stops: the settled-objective stop and the exact step onto the constraints
(`multiple_shooting.ACCEPTABLE`, `SETTLED_*`, `feasible`; docs/fits.md "Direct multiple shooting")."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from scipy.optimize import minimize

from gaitlab.pipeline.documents.fit import Subject
from gaitlab.pipeline.fit import engine_resim, solution, subject_fit, sum_model
from gaitlab.pipeline.fit import multiple_shooting as ms
from gaitlab.pipeline.process_subject import process_for_subject
from tests.conftest import real_trial_path


def _solver(w: ca.MX, g: ca.MX) -> ca.Function:
    return ca.nlpsol("toy", "ipopt", {"x": w, "f": ca.sumsqr(w), "g": g}, {"print_time": False})


def _violation(solver: ca.Function, w: np.ndarray, lbg: list, ubg: list) -> float:
    g = np.asarray(solver.get_function("nlp_g")(w, []), float).ravel()
    return float(np.abs(g - np.clip(g, lbg, ubg)).max())


def test_feasible_meets_nonlinear_constraints_by_the_least_norm_step():
    """From a point near the constraints (a circle, a product, an active and an inactive bound),
    `feasible` lands on them to 1e-10, at the nearest such point up to second order in the distance
    (an independent SLSQP projection): its steps are least-norm Newton steps."""
    w = ca.MX.sym("w", 4)
    g = ca.vertcat(w[0] ** 2 + w[1] ** 2 - 1, w[2] - w[0] * w[1], w[3] - w[0], w[1])
    lbg, ubg = [0.0, 0.0, 0.0, 0.55], [0.0, 0.0, np.inf, 10.0]
    solver = _solver(w, g)
    on = np.array([0.8, 0.6, 0.48, 0.8])  # on every constraint, w3 ≥ w0 active
    start = on + np.array([1e-3, -2e-3, 1.5e-3, 0.5e-3])
    out, left = ms.feasible(solver, start, lbg, ubg, np.ones(4, bool))
    assert left <= ms.FEASIBLE_TOL and _violation(solver, out, lbg, ubg) <= ms.FEASIBLE_TOL
    # the active bound w3 ≥ w0 is held at its bound, the inactive w1 ≤ 10 plays no part
    nearest = minimize(
        lambda x: np.sum((x - start) ** 2),
        start,
        method="SLSQP",
        constraints=[
            {"type": "eq", "fun": lambda x: [x[0] ** 2 + x[1] ** 2 - 1, x[2] - x[0] * x[1], x[3] - x[0]]}
        ],
        options={"ftol": 1e-15, "maxiter": 200},
    ).x
    assert np.abs(out - start).max() > 1e-3  # it did move
    np.testing.assert_allclose(out, nearest, atol=2e-5)


def test_feasible_moves_every_variable_when_the_movable_ones_cannot_meet_the_constraints():
    """Only w1 is movable, but w0 + w1 = 1 and w0 − w1 = 0 need w0 too: it moves as well."""
    w = ca.MX.sym("w", 2)
    solver = _solver(w, ca.vertcat(w[0] + w[1] - 1, w[0] - w[1]))
    out, left = ms.feasible(solver, np.array([0.9, 0.3]), [0.0, 0.0], [0.0, 0.0], np.array([False, True]))
    assert left <= ms.FEASIBLE_TOL
    np.testing.assert_allclose(out, [0.5, 0.5], atol=1e-12)


def test_feasible_says_what_is_left_when_the_constraints_cannot_be_met():
    w = ca.MX.sym("w", 1)
    solver = _solver(w, ca.vertcat(w[0] ** 2 + 1))  # w² + 1 = 0 has no real solution
    _, left = ms.feasible(solver, np.array([0.3]), [0.0], [0.0], np.ones(1, bool))
    assert left >= 1.0


@pytest.fixture(scope="module")
def pig_ds():
    subject = Subject(id="pig3", height_m=1.76, mass_kg=74.0)
    trial = process_for_subject(
        subject, str(real_trial_path("PiG_Motion3_FF.c3d")), str(real_trial_path("PiG_Calibration3_FF.c3d"))
    )
    _, t, segs, hat_m, _ = subject_fit.prepare(subject, [trial], per_side=True)
    cfg = sum_model.FitSettings(body_weight_N=subject.mass_kg * solution.G)
    return sum_model.ds_stage(t, segs, hat_m, cfg), t, cfg


def _strict(monkeypatch):
    """The stop before 18 Dec 2026: constraints to 1e-8, objective change < 1e-9, no settled stop."""
    monkeypatch.setattr(
        ms,
        "ACCEPTABLE",
        {
            "acceptable_tol": 1e-3,
            "acceptable_constr_viol_tol": 1e-8,
            "acceptable_obj_change_tol": 1e-9,
            "acceptable_iter": 5,
        },
    )
    monkeypatch.setattr(ms, "SETTLED_ITERATIONS", 10**9)


def test_pigs_double_support_stops_early_at_the_strict_solves_optimum(pig_ds, monkeypatch):
    """PiG's DS: Gauss–Newton's linear tail (docs/fits.md) cut — far fewer iterations, the same
    objective to 1e-4 and moment nodes to 0.5 N·m — and the engine's re-simulation from each
    sub-phase's start as close to the fitted states as the strict solve's."""
    stage, t, cfg = pig_ds
    fast = sum_model.fit_stage(stage, t, cfg)
    with monkeypatch.context() as patch:
        _strict(patch)
        strict = sum_model.fit_stage(stage, t, cfg)
    assert fast.success and strict.success
    assert fast.iterations < 0.5 * strict.iterations
    assert abs(fast.objective / strict.objective - 1) < 1e-4
    assert np.abs(fast.nodes_Nm - strict.nodes_Nm).max() < 0.5

    def resimulation_gap_rad(res):
        runs = engine_resim.run_stage(stage, res.states[0][0], res.nodes_Nm, [x[0] for x in res.states])
        return max(
            float(np.abs(run.states[:, : run.sub.model.n] - x[:, : run.sub.model.n]).max())
            for run, x in zip(runs, res.states, strict=True)
        )

    assert resimulation_gap_rad(fast) <= 1.1 * resimulation_gap_rad(strict) + 1e-6


def test_a_settled_stop_is_reported_as_such(pig_ds, monkeypatch):
    """With IPOPT's own early stop out of reach, the settled-objective test ends the solve and the
    result says so."""
    stage, t, cfg = pig_ds
    monkeypatch.setattr(ms, "ACCEPTABLE", {**ms.ACCEPTABLE, "acceptable_constr_viol_tol": 1e-12})
    res = sum_model.fit_stage(stage, t, cfg)
    assert res.success and res.message.startswith("objective settled")
