"""Lifted RK4 of the shooting intervals: the chain's accelerations as NLP variables (fast derivatives).

Each RK4 stage needs the chain's accelerations α (and, for a closed chain, the held end's force λ)
from the linear system A(θ) [α; λ] = rhs(θ, ω, M) (Eq. 3.13 / 5.4, `symbolic_chain`). Solving it inside
the NLP makes every derivative go through a linear solve; here [α; λ] of every RK4 stage is an NLP
variable instead and A·[α; λ] − rhs = 0 a constraint (Albersmeyer & Diehl's "lifted Newton"). At any
feasible point the states are exactly the RK4 integration of the same equations with the same steps,
so the optimum, the states and the nodes are those of the solve-based transcription, and the engine's
re-simulation still matches. The residual A·a − rhs and the ground force are small SX functions of
the state and the segment parameters, compiled once per machine (`compiled`), so no symbolic graph
is built per subject.

Layout per sub-phase with N intervals and s RK4 steps per interval: node accelerations (n_a, N+1)
(RK4 stage 1 of the first step of each interval, and the GRF at the nodes) and stage accelerations
(n_a, N·(4s − 1)), blocks of N columns in (step, stage) order, stage 1 of step 0 excluded.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from typing import Any

import casadi as ca
import numpy as np

from gaitlab.pipeline.dynamics import symbolic_chain as sc
from gaitlab.pipeline.fit import compiled as cc

RK4_STAGES = ((0.0, 0), (0.5, 1), (0.5, 1), (1.0, 2))  # (fraction of h from the step start, moment instant)


def param_vector(p: sc.ChainLike) -> np.ndarray:
    """(5n,) m, d, e, l, I of the chain's links, the compiled functions' parameter input."""
    return np.concatenate([np.asarray(v, float) for v in (p.m_kg, p.d_m, p.e_m, p.l_m, p.I_kgm2)])


def symbolic_params(p_sym: Any, n: int, gravity_m_s2: float) -> sc.ChainParams:
    m, d, e, length, inertia = (tuple(p_sym[k * n + i] for i in range(n)) for k in range(5))
    return sc.ChainParams(m, d, e, length, inertia, gravity_m_s2)


def linear_system(
    p: sc.ChainLike, closed: bool, th: Sequence[Any], om: Sequence[Any], chain_m: Sequence[Any]
) -> tuple[ca.SX, ca.SX]:
    """(A, rhs) of the chain's acceleration equations (Eq. 3.13; closed: Eq. 5.4 with λ), CasADi."""
    n = p.n
    b_mat, bias = sc.mass_matrix_and_bias(p, th, om, sc.CASADI)
    q = sc.generalised_forces(chain_m, n)
    rows = [list(b_mat[k]) for k in range(n)]
    rhs = [q[k] - bias[k] for k in range(n)]
    if closed:
        f = sc.end_constraint_jacobian(p, th, sc.CASADI)
        rows = [rows[k] + [-f[0][k], -f[1][k]] for k in range(n)]
        rows += [list(f[0]) + [0.0, 0.0], list(f[1]) + [0.0, 0.0]]
        us = [(-ca.sin(t), ca.cos(t)) for t in th]
        rhs += [
            sum(p.l_m[j] * us[j][0] * om[j] ** 2 for j in range(n)),
            sum(p.l_m[j] * us[j][1] * om[j] ** 2 for j in range(n)),
        ]
    return ca.vertcat(*[ca.horzcat(*r) for r in rows]), ca.vertcat(*rhs)


def n_accel(n: int, closed: bool) -> int:
    return n + (2 if closed else 0)


def _symbols(
    n: int, closed: bool, n_moments: int, gravity_m_s2: float
) -> tuple[ca.SX, ca.SX, ca.SX, sc.ChainParams, ca.SX, ca.SX]:
    x, m, p = ca.SX.sym("x", 2 * n), ca.SX.sym("m", n_moments), ca.SX.sym("p", 5 * n)
    params = symbolic_params(p, n, gravity_m_s2)
    a_mat, rhs = linear_system(
        params,
        closed,
        [x[i] for i in range(n)],
        [x[n + i] for i in range(n)],
        [m[i] for i in range(n_moments)],
    )
    return x, m, p, params, a_mat, rhs


@functools.cache
def residual(n: int, closed: bool, n_moments: int, gravity_m_s2: float) -> ca.Function:
    """Compiled r(x, a, m, p) = A(θ) a − rhs(θ, ω, m): zero when a = [α; λ] are the chain's."""
    x, m, p, _, a_mat, rhs = _symbols(n, closed, n_moments, gravity_m_s2)
    a = ca.SX.sym("a", n_accel(n, closed))
    fn = ca.Function(
        f"lift_r{n}{'c' if closed else 'o'}{n_moments}",
        [x, a, m, p],
        [ca.mtimes(a_mat, a) - rhs],
        ["x", "a", "m", "p"],
        ["r"],
    )
    return cc.compiled(fn, n_const=1)


@functools.cache
def accelerations(n: int, closed: bool, n_moments: int, gravity_m_s2: float) -> ca.Function:
    """a(x, m, p) = A⁻¹ rhs, numerically (the start guess of the lifted variables)."""
    x, m, p, _, a_mat, rhs = _symbols(n, closed, n_moments, gravity_m_s2)
    system = ca.Function("system", [x, m, p], [a_mat, rhs])
    xm, mm, pm = ca.MX.sym("x", 2 * n), ca.MX.sym("m", n_moments), ca.MX.sym("p", 5 * n)
    a_mx, rhs_mx = system(xm, mm, pm)
    return ca.Function("accel", [xm, mm, pm], [ca.solve(a_mx, rhs_mx, "qr")])


@functools.cache
def ground_force(n: int, closed: bool, gravity_m_s2: float) -> ca.Function:
    """Compiled (x, a, c) -> (lead x, lead y, trail x, trail y) GRF in %BW, c = (p, resting mass kg,
    100 / body weight N): total = Σ m_i (a_i + g) + resting mass · g; trail = λ; lead = total − trail
    (thesis §4.3.4, §5.2.4)."""
    x, c, a = ca.SX.sym("x", 2 * n), ca.SX.sym("c", 5 * n + 2), ca.SX.sym("a", n_accel(n, closed))
    params = symbolic_params(c, n, gravity_m_s2)
    th, om = [x[i] for i in range(n)], [x[n + i] for i in range(n)]
    fx, fy = sc.total_ground_force(params, th, om, [a[i] for i in range(n)], sc.CASADI, c[5 * n])
    lam = (a[n], a[n + 1]) if closed else (0.0, 0.0)
    scale = c[5 * n + 1]
    out = ca.vertcat((fx - lam[0]) * scale, (fy - lam[1]) * scale, lam[0] * scale, lam[1] * scale)
    return cc.compiled(
        ca.Function(f"lift_grf{n}{'c' if closed else 'o'}", [x, a, c], [out], ["x", "a", "c"], ["f"]),
        n_const=1,
    )


StageAccel = Callable[[int, int, Any, Any], Any]


def rk4_sweep(n: int, n_sub: int, x0: Any, h_row: np.ndarray, moments: Any, stage_accel: StageAccel) -> Any:
    """Interval ends (2n, N) of RK4 from the interval starts x0 (2n, N), all intervals at once (MX or
    DM). h_row (N,): step of each interval; moments[s][j] (n_m, N): chain moments at step s, instant
    j (0 start, 1 middle, 2 end); stage_accel(s, q, state, m) -> (n_a, N) accelerations of RK4 stage q."""
    h = ca.repmat(ca.DM(np.asarray(h_row, float)).T, 2 * n, 1)
    xs = x0
    for s in range(n_sub):
        ks: list[Any] = []
        for q, (frac, inst) in enumerate(RK4_STAGES):
            state = xs if q == 0 else xs + frac * h * ks[-1]
            a = stage_accel(s, q, state, moments[s][inst])
            ks.append(ca.vertcat(state[n:, :], a[:n, :]))
        xs = xs + h / 6.0 * (ks[0] + 2 * ks[1] + 2 * ks[2] + ks[3])
    return xs


def stage_block(s: int, q: int) -> int:
    """Block index of RK4 stage q of step s in the stage-acceleration layout."""
    return 4 * s + q - 1
