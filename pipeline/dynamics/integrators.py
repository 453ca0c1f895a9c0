"""Fixed-step integration of a chain with holds, loop closure and located events (compiled).

Two schemes on the state (θ, θ̇), both fixed step (the thesis integrates at 1 ms):
- "rk4": classical 4th-order Runge–Kutta, the accurate default (global error O(Δt⁴)).
- "taylor": the thesis's scheme, Eqs 3.37–3.39 with their lost dots restored
  (../shared/reference/README.md): θ̈(t) and the backward difference j = (θ̈(t) − θ̈(t−Δt))/Δt for
  the third derivative,
      θ(t+Δt) = θ + θ̇Δt + (½θ̈ + ⅙ jΔt)Δt²,      θ̇(t+Δt) = θ̇ + (θ̈ + ½ jΔt)Δt
  (global error O(Δt²)). On the first step (and after an event) there is no history: j = 0.

Events: after each step the event functions are compared with their values at the step's start;
a fall from > 0 to ≤ 0 is located by Illinois root finding on the step's interpolant (cubic Hermite
in θ and θ̇ for RK4, the Taylor polynomial itself for "taylor"), the step is redone to the event time,
the event's action applied (a hold released, or the run ended), and the step completed from there, so
the output stays on the grid k·Δt and events are timed to the integrator's accuracy, not to the step.

Event functions (state-dependent, evaluated with the dynamics):
- hold release ("cop_at_pivot"): side · (ground moment on the held segment), > 0 while the COP lies
  on the contact side of the pivot;
- contact unloaded: the vertical GRF at each contact (total for one contact; λ_y for the far end and
  total − λ_y for joint 1 in a closed chain), ends the run with status LEFT_GROUND;
- angle reached: sign · (θ_k − value), ends the run.

`run_kernel` is the whole simulation in one compiled call (see simulation.simulate for its arguments).
Status codes: 0 completed, 1 ended by an angle event, 2 left the ground, 3 loop cannot close,
4 numerical failure. Event kinds: 0 hold released, 1 contact unloaded, 2 angle reached.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, TypeVar

import numpy as np
from numba import njit
from numba.core.cpu import CPUTargetOptions

from gaitlab.pipeline.dynamics.chain_kinematics import momentum_rate_kernel
from gaitlab.pipeline.dynamics.closed_chain import (
    close_loop_kernel,
    constrained_dynamics_kernel,
    ground_hold_count,
    held_at_ground_kernel,
)
from gaitlab.pipeline.dynamics.energy import energy_kernel
from gaitlab.pipeline.dynamics.moment_splines import evaluate_kernel as moments_at
from gaitlab.pipeline.dynamics.open_chain import forward_dynamics_kernel, mass_bias_kernel

RK4, TAYLOR = 0, 1
OK, ANGLE_EVENT, LEFT_GROUND, LOOP_OPEN, NUMERICAL = 0, 1, 2, 3, 4
EV_RELEASE, EV_UNLOADED, EV_ANGLE = 0, 1, 2

# Hot-path helpers take every array as an argument and index elements. Under numba's reference
# counting (NRT) every array handed to an inlined helper, pulled out of a tuple or sliced is a new
# reference, and the atomic increments/decrements were ~40 % of the run time even so (perf:
# NRT_incref, NRT_decref). So the integration (`_integrate` and its out-of-line helpers) is compiled
# without NRT: nothing there allocates (`run_kernel` allocates and owns all the arrays for the call;
# copies into slices are element loops, as an array-to-array slice assignment may allocate).
# "contract" lets LLVM fuse multiply-adds (FMA: rounding-level differences only; no other fast-math
# assumption, so the NaN/inf checks still hold).
# `_nrt` is an underscore option of numba (present in 0.59–0.68): where a numba lacks it, the same
# code compiles with reference counting, slower but the same results.
# (Any: `_nrt` is not in numba's typed signature of njit.)
STEP_FLAGS: dict[str, Any] = dict(
    fastmath={"contract"}, **({"_nrt": False} if hasattr(CPUTargetOptions, "_nrt") else {})
)

_Function = TypeVar("_Function", bound=Callable[..., object])


def step_njit(function: _Function) -> _Function:
    """`njit(**STEP_FLAGS)(function)`, typed as the function it compiles (the dispatcher is called the
    same way; numba's typed njit cannot take the untyped flag dictionary)."""
    return njit(**STEP_FLAGS)(function)


@njit(inline="always")
def _evaluate(
    t: float,
    theta: np.ndarray,
    omega: np.ndarray,
    P: np.ndarray,
    cfg_i: np.ndarray,
    cfg_f: np.ndarray,
    breaks: np.ndarray,
    coefs: np.ndarray,
    hseg: np.ndarray,
    hjoint: np.ndarray,
    hact: np.ndarray,
    work: np.ndarray,
    K: np.ndarray,
    rhs: np.ndarray,
    B: np.ndarray,
    C: np.ndarray,
    M: np.ndarray,
    alpha: np.ndarray,
    lam: np.ndarray,
    mu: np.ndarray,
) -> int:
    """Dynamics at (t, θ, θ̇): dependents closed in place, then α, λ, μ. Returns a status code."""
    if cfg_i[0] and not close_loop_kernel(theta, omega, P, cfg_f[1], cfg_f[2], cfg_i[1], cfg_i[2], cfg_f[3]):
        return LOOP_OPEN
    moments_at(breaks, coefs, t, M)
    if not constrained_dynamics_kernel(
        theta, omega, M, P, cfg_f[0], cfg_i[0], hseg, hjoint, hact, work, K, rhs, B, C, alpha, lam, mu
    ):
        return NUMERICAL
    for i in range(alpha.shape[0]):
        if not math.isfinite(alpha[i]):
            return NUMERICAL
    return OK


_evaluate_call = step_njit(_evaluate.py_func)  # the same, out of line, for the rare call sites

# Fast paths for the common cases, with few arguments (measured with NRT: the full _evaluate inlined
# cost 0.26 µs more per evaluation than these).
MODE_OPEN, MODE_GROUND_HELD, MODE_GENERAL = 0, 1, 2


@njit(inline="always")
def _mode(cfg_i: np.ndarray, hjoint: np.ndarray, hact: np.ndarray) -> int:
    """MODE_OPEN: open chain, nothing held; MODE_GROUND_HELD: open chain, segment 0 held by the ground
    pivot only (the flat foot); MODE_GENERAL: anything else (closed chain, internal holds)."""
    if cfg_i[0]:
        return MODE_GENERAL
    count = ground_hold_count(hjoint, hact)
    return MODE_OPEN if count == 0 else (MODE_GROUND_HELD if count == 1 else MODE_GENERAL)


@njit(inline="always")
def _finite(alpha: np.ndarray) -> int:
    for i in range(alpha.shape[0]):
        if not math.isfinite(alpha[i]):
            return NUMERICAL
    return OK


@njit(inline="always")
def _evaluate_open(
    t: float,
    theta: np.ndarray,
    omega: np.ndarray,
    P: np.ndarray,
    g: float,
    breaks: np.ndarray,
    coefs: np.ndarray,
    work: np.ndarray,
    B: np.ndarray,
    C: np.ndarray,
    M: np.ndarray,
    alpha: np.ndarray,
) -> int:
    moments_at(breaks, coefs, t, M)
    if not forward_dynamics_kernel(theta, omega, M, P, g, work, B, C, alpha):
        return NUMERICAL
    return _finite(alpha)


@njit(inline="always")
def _evaluate_ground_held(
    t: float,
    theta: np.ndarray,
    omega: np.ndarray,
    P: np.ndarray,
    g: float,
    breaks: np.ndarray,
    coefs: np.ndarray,
    hact: np.ndarray,
    work: np.ndarray,
    B: np.ndarray,
    C: np.ndarray,
    M: np.ndarray,
    rhs: np.ndarray,
    alpha: np.ndarray,
    mu: np.ndarray,
) -> int:
    moments_at(breaks, coefs, t, M)
    mass_bias_kernel(theta, omega, M, P, g, work, B, C)
    if not held_at_ground_kernel(B, C, hact, rhs, alpha, mu):
        return NUMERICAL
    return _finite(alpha)


@njit(inline="always")
def _event_values(
    theta: np.ndarray,
    omega: np.ndarray,
    alpha: np.ndarray,
    lam: np.ndarray,
    mu: np.ndarray,
    P: np.ndarray,
    cfg_i: np.ndarray,
    cfg_f: np.ndarray,
    hold_i: np.ndarray,
    hold_f: np.ndarray,
    hact: np.ndarray,
    ang_i: np.ndarray,
    ang_f: np.ndarray,
    work: np.ndarray,
    force: np.ndarray,
    out: np.ndarray,
) -> None:
    """Event functions (n_holds + 2 + n_angles,); an event fires when one falls from > 0 to ≤ 0.
    `work` must hold the trigonometry of this state (call right after _evaluate at it)."""
    nh = hold_i.shape[0]
    for h in range(nh):
        out[h] = 1.0
        if hact[h] and hold_i[h, 2]:
            ground = -mu[h] if hold_i[h, 1] == 0 else mu[h]
            out[h] = hold_f[h] * ground
    out[nh], out[nh + 1] = 1.0, 1.0
    if cfg_i[3]:
        momentum_rate_kernel(work, omega, alpha, P, force)
        force[1] += cfg_f[0] * cfg_f[4]
        if cfg_i[0]:
            out[nh], out[nh + 1] = force[1] - lam[1], lam[1]
        else:
            out[nh] = force[1]
    for a in range(ang_i.shape[0]):
        out[nh + 2 + a] = ang_f[a, 1] * (theta[ang_i[a]] - ang_f[a, 0])


@njit(inline="always")
def _taylor(
    theta: np.ndarray,
    omega: np.ndarray,
    alpha: np.ndarray,
    jerk: np.ndarray,
    h: float,
    th_out: np.ndarray,
    om_out: np.ndarray,
) -> None:
    for i in range(theta.shape[0]):
        th_out[i] = theta[i] + omega[i] * h + (0.5 * alpha[i] + jerk[i] * h / 6.0) * h * h
        om_out[i] = omega[i] + (alpha[i] + 0.5 * jerk[i] * h) * h


@njit(inline="always")
def _hermite(
    theta0: np.ndarray,
    omega0: np.ndarray,
    alpha0: np.ndarray,
    theta1: np.ndarray,
    omega1: np.ndarray,
    alpha1: np.ndarray,
    h: float,
    s: float,
    th_out: np.ndarray,
    om_out: np.ndarray,
) -> None:
    s2, s3 = s * s, s * s * s
    h00, h10, h01, h11 = 2 * s3 - 3 * s2 + 1, s3 - 2 * s2 + s, -2 * s3 + 3 * s2, s3 - s2
    for i in range(theta0.shape[0]):
        th_out[i] = h00 * theta0[i] + h10 * h * omega0[i] + h01 * theta1[i] + h11 * h * omega1[i]
        om_out[i] = h00 * omega0[i] + h10 * h * alpha0[i] + h01 * omega1[i] + h11 * h * alpha1[i]


@njit(inline="always")
def _rk4(
    mode: int,
    t: float,
    h: float,
    theta: np.ndarray,
    omega: np.ndarray,
    alpha: np.ndarray,
    P: np.ndarray,
    cfg_i: np.ndarray,
    cfg_f: np.ndarray,
    breaks: np.ndarray,
    coefs: np.ndarray,
    hseg: np.ndarray,
    hjoint: np.ndarray,
    hact: np.ndarray,
    work: np.ndarray,
    K: np.ndarray,
    rhs: np.ndarray,
    B: np.ndarray,
    C: np.ndarray,
    M: np.ndarray,
    lam: np.ndarray,
    mu: np.ndarray,
    stage: np.ndarray,
    ts: np.ndarray,
    os_: np.ndarray,
    a_st: np.ndarray,
    th_out: np.ndarray,
    om_out: np.ndarray,
) -> int:
    """One RK4 step of size h from (θ, θ̇) with θ̈ = alpha known; result in th_out, om_out.
    stage (3, n) / a_st (3, n): stage velocities (after the closure fixed their dependent entries) and
    accelerations. One evaluation site per path in a loop (a written-out version with a dispatch
    helper measured 10-25 % slower), so each inlined path is compiled once."""
    n = theta.shape[0]
    for stage_index in range(3):
        step = h if stage_index == 2 else 0.5 * h
        for i in range(n):
            w = omega[i] if stage_index == 0 else stage[stage_index - 1, i]
            a = alpha[i] if stage_index == 0 else a_st[stage_index - 1, i]
            ts[i] = theta[i] + step * w
            os_[i] = omega[i] + step * a
        if mode == MODE_OPEN:
            st = _evaluate_open(t + step, ts, os_, P, cfg_f[0], breaks, coefs, work, B, C, M, th_out)
        elif mode == MODE_GROUND_HELD:
            st = _evaluate_ground_held(
                t + step, ts, os_, P, cfg_f[0], breaks, coefs, hact, work, B, C, M, rhs, th_out, mu
            )
        else:
            st = _evaluate_call(
                t + step,
                ts,
                os_,
                P,
                cfg_i,
                cfg_f,
                breaks,
                coefs,
                hseg,
                hjoint,
                hact,
                work,
                K,
                rhs,
                B,
                C,
                M,
                th_out,
                lam,
                mu,
            )
        if st:
            return st
        for i in range(n):
            stage[stage_index, i] = os_[i]
            a_st[stage_index, i] = th_out[i]
    for i in range(n):
        th_out[i] = theta[i] + h / 6.0 * (omega[i] + 2.0 * (stage[0, i] + stage[1, i]) + stage[2, i])
        om_out[i] = omega[i] + h / 6.0 * (alpha[i] + 2.0 * (a_st[0, i] + a_st[1, i]) + a_st[2, i])
    return OK


@njit(inline="always")
def _accept(
    theta: np.ndarray,
    omega: np.ndarray,
    alpha: np.ndarray,
    lam: np.ndarray,
    mu: np.ndarray,
    th1: np.ndarray,
    om1: np.ndarray,
    a1: np.ndarray,
    lam1: np.ndarray,
    mu1: np.ndarray,
) -> None:
    for i in range(theta.shape[0]):
        theta[i], omega[i], alpha[i] = th1[i], om1[i], a1[i]
    lam[0], lam[1] = lam1[0], lam1[1]
    for i in range(mu.shape[0]):
        mu[i] = mu1[i]


def output_columns(n: int, n_holds: int) -> dict[str, slice]:
    """Column layout of run_kernel's `out (rows, width)` array."""
    names = (
        ("time_s", 1),
        ("theta", n),
        ("omega", n),
        ("alpha", n),
        ("moments", n),
        ("end_moment", 1),
        ("lam", 2),
        ("grf", 2),
        ("energy", 1),
        ("mu", n_holds),
    )
    columns, start = {}, 0
    for name, width in names:
        columns[name] = slice(start, start + width)
        start += width
    return columns


@njit(inline="always")
def _write(
    k: int,
    t: float,
    theta: np.ndarray,
    omega: np.ndarray,
    alpha: np.ndarray,
    lam: np.ndarray,
    mu: np.ndarray,
    P: np.ndarray,
    cfg_f: np.ndarray,
    hold_i: np.ndarray,
    hact: np.ndarray,
    breaks: np.ndarray,
    coefs: np.ndarray,
    M: np.ndarray,
    work: np.ndarray,
    force: np.ndarray,
    out: np.ndarray,
) -> None:
    """One output row; `work` must hold this state's trigonometry (right after _evaluate at it)."""
    n, nh = theta.shape[0], hold_i.shape[0]
    out[k, 0] = t
    moments_at(breaks, coefs, t, M)
    for i in range(n):
        out[k, 1 + i], out[k, 1 + n + i], out[k, 1 + 2 * n + i] = theta[i], omega[i], alpha[i]
        out[k, 1 + 3 * n + i] = M[i]
    base = 1 + 4 * n
    out[k, base] = 0.0
    for h in range(nh):
        out[k, base + 6 + h] = mu[h] if hact[h] else 0.0
        if hact[h]:
            if hold_i[h, 1] < n:
                out[k, 1 + 3 * n + hold_i[h, 1]] += mu[h]
            else:
                out[k, base] += mu[h]
    momentum_rate_kernel(work, omega, alpha, P, force)
    out[k, base + 1], out[k, base + 2] = lam[0], lam[1]
    out[k, base + 3], out[k, base + 4] = force[0], force[1] + cfg_f[0] * cfg_f[4]
    out[k, base + 5] = energy_kernel(work, omega, P, cfg_f[0])


@step_njit
def _locate(
    event: int,
    t: float,
    h: float,
    method: int,
    theta0: np.ndarray,
    omega0: np.ndarray,
    alpha0: np.ndarray,
    jerk: np.ndarray,
    theta1: np.ndarray,
    omega1: np.ndarray,
    alpha1: np.ndarray,
    g_start: float,
    g_end: float,
    P: np.ndarray,
    cfg_i: np.ndarray,
    cfg_f: np.ndarray,
    breaks: np.ndarray,
    coefs: np.ndarray,
    hold_i: np.ndarray,
    hold_f: np.ndarray,
    hseg: np.ndarray,
    hjoint: np.ndarray,
    hact: np.ndarray,
    ang_i: np.ndarray,
    ang_f: np.ndarray,
    work: np.ndarray,
    K: np.ndarray,
    rhs: np.ndarray,
    B: np.ndarray,
    C: np.ndarray,
    M: np.ndarray,
    force: np.ndarray,
    th: np.ndarray,
    om: np.ndarray,
    al: np.ndarray,
    lam: np.ndarray,
    mu: np.ndarray,
    g: np.ndarray,
) -> float:
    """Time after t (≤ h) where event function `event` first reaches 0 on the step's interpolant
    (Illinois regula falsi; returns the bracket end where the function is ≤ 0)."""
    a, b, ga, gb, side = 0.0, h, g_start, g_end, 0
    for _ in range(100):
        tau = 0.5 * (a + b) if gb == ga else (a * gb - b * ga) / (gb - ga)
        if not (a < tau < b):
            tau = 0.5 * (a + b)
        if method == TAYLOR:
            _taylor(theta0, omega0, alpha0, jerk, tau, th, om)
        else:
            _hermite(theta0, omega0, alpha0, theta1, omega1, alpha1, h, tau / h, th, om)
        value = -1.0
        if (
            _evaluate_call(
                t + tau,
                th,
                om,
                P,
                cfg_i,
                cfg_f,
                breaks,
                coefs,
                hseg,
                hjoint,
                hact,
                work,
                K,
                rhs,
                B,
                C,
                M,
                al,
                lam,
                mu,
            )
            == OK
        ):
            _event_values(
                th, om, al, lam, mu, P, cfg_i, cfg_f, hold_i, hold_f, hact, ang_i, ang_f, work, force, g
            )
            value = g[event]
        if value > 0:
            a, ga = tau, value
            if side == 1:
                gb *= 0.5
            side = 1
        else:
            b, gb = tau, value
            if side == -1:
                ga *= 0.5
            side = -1
        if b - a <= 1e-13 * max(1.0, t):
            break
    return b


@njit(cache=True)
def run_kernel(
    P: np.ndarray,
    cfg_i: np.ndarray,
    cfg_f: np.ndarray,
    breaks: np.ndarray,
    coefs: np.ndarray,
    hold_i: np.ndarray,
    hold_f: np.ndarray,
    hact: np.ndarray,
    ang_i: np.ndarray,
    ang_f: np.ndarray,
    theta0: np.ndarray,
    omega0: np.ndarray,
    dt: float,
    nsteps: int,
    method: int,
    out: np.ndarray,
    ev_time: np.ndarray,
    ev_kind: np.ndarray,
    ev_index: np.ndarray,
) -> tuple[int, int, int]:
    """The whole fixed-step simulation; returns (status, samples written, events recorded).

    P (5, n) chain; cfg_i = [closed, dep_a, dep_b, stop_when_unloaded, k0]; cfg_f = [g, end_x, end_y,
    branch, total mass, start time, end time] (the steps end at (k0 + 1)·dt, (k0 + 2)·dt, … and at the
    end time); hold_i (nh, 3) = [segment, joint, releases]; hold_f (nh,) contact side;
    hact (nh,) 1 while held (updated); ang_i (na,), ang_f (na, 2) = [value, sign]; out (rows, width)
    in `output_columns` layout. Allocates the scratch arrays and runs `_integrate` on them (one long
    function: splitting it would pass ~40 arrays per call).
    """
    n, nh = theta0.shape[0], hold_i.shape[0]
    ne, size, nmu = nh + 2 + ang_i.shape[0], n + 2 + nh, max(nh, 1)
    scratch = (
        hold_i[:, 0].copy(),
        hold_i[:, 1].copy(),  # hseg, hjoint
        np.empty((4, n)),
        np.empty((size, size)),
        np.empty(size),
        np.empty((n, n)),  # work, K, rhs, B
        np.empty(n),
        np.empty(n),  # C, M
        np.empty((3, n)),
        np.empty((3, n)),
        np.empty(n),
        np.empty(n),  # stage, a_st, ts, os_
        np.zeros(2),
        np.zeros(nmu),
        np.empty(2),  # lam_s, mu_s (λ stays 0 in the open fast paths), force
        np.empty(n),
        np.zeros(2),
        np.zeros(nmu),  # alpha, lam, mu
        np.empty(n),
        np.empty(n),
        np.empty(n),
        np.zeros(2),
        np.zeros(nmu),  # th1, om1, a1, lam1, mu1
        np.empty(n),
        np.empty(n),
        np.empty(n),
        np.empty(2),
        np.empty(nmu),
        np.empty(ne),  # thx … gx
        np.zeros(n),
        np.empty(ne),
        np.empty(ne),
    )  # jerk, g0, g1
    return _integrate(
        P,
        cfg_i,
        cfg_f,
        breaks,
        coefs,
        hold_i,
        hold_f,
        hact,
        ang_i,
        ang_f,
        theta0.copy(),
        omega0.copy(),
        dt,
        nsteps,
        method,
        out,
        ev_time,
        ev_kind,
        ev_index,
        scratch,
    )


@step_njit  # no reference counting (see the top of the module)
def _integrate(
    P: np.ndarray,
    cfg_i: np.ndarray,
    cfg_f: np.ndarray,
    breaks: np.ndarray,
    coefs: np.ndarray,
    hold_i: np.ndarray,
    hold_f: np.ndarray,
    hact: np.ndarray,
    ang_i: np.ndarray,
    ang_f: np.ndarray,
    theta: np.ndarray,
    omega: np.ndarray,
    dt: float,
    nsteps: int,
    method: int,
    out: np.ndarray,
    ev_time: np.ndarray,
    ev_kind: np.ndarray,
    ev_index: np.ndarray,
    scratch: tuple[np.ndarray, ...],
) -> tuple[int, int, int]:
    (
        hseg,
        hjoint,
        work,
        K,
        rhs,
        B,
        C,
        M,
        stage,
        a_st,
        ts,
        os_,
        lam_s,
        mu_s,
        force,
        alpha,
        lam,
        mu,
        th1,
        om1,
        a1,
        lam1,
        mu1,
        thx,
        omx,
        alx,
        lamx,
        mux,
        gx,
        jerk,
        g0,
        g1,
    ) = scratch
    n, nh = theta.shape[0], hold_i.shape[0]
    ne = nh + 2 + ang_i.shape[0]
    n_ev, t = 0, cfg_f[5]
    for attempt in range(2):  # a hold whose COP is already past its pivot lets go at once
        status = _evaluate_call(
            t,
            theta,
            omega,
            P,
            cfg_i,
            cfg_f,
            breaks,
            coefs,
            hseg,
            hjoint,
            hact,
            work,
            K,
            rhs,
            B,
            C,
            M,
            alpha,
            lam,
            mu,
        )
        if status != OK:
            return status, 0, n_ev
        _event_values(
            theta, omega, alpha, lam, mu, P, cfg_i, cfg_f, hold_i, hold_f, hact, ang_i, ang_f, work, force, g0
        )
        for h in range(nh):
            if attempt == 0 and hact[h] and hold_i[h, 2] and g0[h] <= 0:
                hact[h] = 0
                ev_time[n_ev], ev_kind[n_ev], ev_index[n_ev] = t, EV_RELEASE, h
                n_ev += 1
    _write(0, t, theta, omega, alpha, lam, mu, P, cfg_f, hold_i, hact, breaks, coefs, M, work, force, out)
    if g0[nh] <= 0 or g0[nh + 1] <= 0:
        ev_time[n_ev], ev_kind[n_ev], ev_index[n_ev] = t, EV_UNLOADED, 0 if g0[nh] <= 0 else 1
        return LEFT_GROUND, 1, n_ev + 1
    for k in range(nsteps):
        t_target = min((cfg_i[4] + k + 1) * dt, cfg_f[6])  # the grid k·dt after the start; the end
        while True:
            h = t_target - t
            mode = _mode(cfg_i, hjoint, hact)
            for attempt in range(2):  # 0: the whole (remaining) step; 1: redo it up to the event
                if method == TAYLOR:
                    _taylor(theta, omega, alpha, jerk, h, th1, om1)
                    status = OK
                else:
                    status = _rk4(
                        mode,
                        t,
                        h,
                        theta,
                        omega,
                        alpha,
                        P,
                        cfg_i,
                        cfg_f,
                        breaks,
                        coefs,
                        hseg,
                        hjoint,
                        hact,
                        work,
                        K,
                        rhs,
                        B,
                        C,
                        M,
                        lam_s,
                        mu_s,
                        stage,
                        ts,
                        os_,
                        a_st,
                        th1,
                        om1,
                    )
                if status == OK:
                    if mode == MODE_OPEN:
                        status = _evaluate_open(
                            t + h, th1, om1, P, cfg_f[0], breaks, coefs, work, B, C, M, a1
                        )
                    elif mode == MODE_GROUND_HELD:
                        status = _evaluate_ground_held(
                            t + h, th1, om1, P, cfg_f[0], breaks, coefs, hact, work, B, C, M, rhs, a1, mu1
                        )
                    else:
                        status = _evaluate_call(
                            t + h,
                            th1,
                            om1,
                            P,
                            cfg_i,
                            cfg_f,
                            breaks,
                            coefs,
                            hseg,
                            hjoint,
                            hact,
                            work,
                            K,
                            rhs,
                            B,
                            C,
                            M,
                            a1,
                            lam1,
                            mu1,
                        )
                if status != OK:
                    return status, k + 1, n_ev
                if attempt == 1:
                    break
                _event_values(
                    th1,
                    om1,
                    a1,
                    lam1,
                    mu1,
                    P,
                    cfg_i,
                    cfg_f,
                    hold_i,
                    hold_f,
                    hact,
                    ang_i,
                    ang_f,
                    work,
                    force,
                    g1,
                )
                first, tau_first = -1, h
                for ev in range(ne):
                    if g0[ev] > 0 and g1[ev] <= 0:
                        tau = _locate(
                            ev,
                            t,
                            h,
                            method,
                            theta,
                            omega,
                            alpha,
                            jerk,
                            th1,
                            om1,
                            a1,
                            g0[ev],
                            g1[ev],
                            P,
                            cfg_i,
                            cfg_f,
                            breaks,
                            coefs,
                            hold_i,
                            hold_f,
                            hseg,
                            hjoint,
                            hact,
                            ang_i,
                            ang_f,
                            work,
                            K,
                            rhs,
                            B,
                            C,
                            M,
                            force,
                            thx,
                            omx,
                            alx,
                            lamx,
                            mux,
                            gx,
                        )
                        if first < 0 or tau < tau_first:
                            first, tau_first = ev, tau
                if first < 0:
                    break
                h = min(tau_first, h)  # redo up to the event (also restores `work` for this state)
            if first < 0:
                if method == TAYLOR:
                    for i in range(n):
                        jerk[i] = (a1[i] - alpha[i]) / h if h >= 0.25 * dt else 0.0
                _accept(theta, omega, alpha, lam, mu, th1, om1, a1, lam1, mu1)
                for i in range(ne):
                    g0[i] = g1[i]
                t = t_target
                break
            _accept(theta, omega, alpha, lam, mu, th1, om1, a1, lam1, mu1)
            t = t + h
            jerk[:] = 0.0
            kind = EV_RELEASE if first < nh else (EV_UNLOADED if first < nh + 2 else EV_ANGLE)
            ev_time[n_ev], ev_kind[n_ev] = t, kind
            ev_index[n_ev] = first if first < nh else (first - nh if first < nh + 2 else first - nh - 2)
            n_ev += 1
            if kind != EV_RELEASE:
                _write(
                    k + 1,
                    t,
                    theta,
                    omega,
                    alpha,
                    lam,
                    mu,
                    P,
                    cfg_f,
                    hold_i,
                    hact,
                    breaks,
                    coefs,
                    M,
                    work,
                    force,
                    out,
                )
                return (LEFT_GROUND if kind == EV_UNLOADED else ANGLE_EVENT), k + 2, n_ev
            hact[first] = 0
            status = _evaluate_call(
                t,
                theta,
                omega,
                P,
                cfg_i,
                cfg_f,
                breaks,
                coefs,
                hseg,
                hjoint,
                hact,
                work,
                K,
                rhs,
                B,
                C,
                M,
                alpha,
                lam,
                mu,
            )
            if status != OK or n_ev >= ev_time.shape[0]:
                return NUMERICAL if status == OK else status, k + 1, n_ev
            _event_values(
                theta,
                omega,
                alpha,
                lam,
                mu,
                P,
                cfg_i,
                cfg_f,
                hold_i,
                hold_f,
                hact,
                ang_i,
                ang_f,
                work,
                force,
                g0,
            )
        _write(
            k + 1, t, theta, omega, alpha, lam, mu, P, cfg_f, hold_i, hact, breaks, coefs, M, work, force, out
        )
    return OK, nsteps + 1, n_ev
