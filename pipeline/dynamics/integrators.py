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

from collections import namedtuple

import numpy as np
from numba import njit

from pipeline.dynamics.chain_kinematics import momentum_rate_kernel
from pipeline.dynamics.closed_chain import close_loop_kernel, constrained_dynamics_kernel
from pipeline.dynamics.energy import energy_kernel
from pipeline.dynamics.moment_splines import evaluate_kernel as moments_at

RK4, TAYLOR = 0, 1
OK, ANGLE_EVENT, LEFT_GROUND, LOOP_OPEN, NUMERICAL = 0, 1, 2, 3, 4
EV_RELEASE, EV_UNLOADED, EV_ANGLE = 0, 1, 2

Workspace = namedtuple("Workspace", "W K rhs B M lam mu ts os a2 a3 a4 o2 o3 o4 force")


@njit(cache=True)
def _workspace(n, nh):
    size = n + 2 + nh
    return Workspace(np.empty(n), np.empty((size, size)), np.empty(size), np.empty((n, n)), np.empty(n),
                     np.empty(2), np.empty(max(nh, 1)), np.empty(n), np.empty(n), np.empty(n), np.empty(n),
                     np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(2))


@njit(cache=True)
def _evaluate(t, theta, omega, P, cfg_i, cfg_f, breaks, coefs, hold_i, hold_active, W, K, rhs, B, M,
              alpha, lam, mu) -> int:
    """Dynamics at (t, θ, θ̇): dependents closed in place, then α, λ, μ. Returns a status code."""
    if cfg_i[0] and not close_loop_kernel(theta, omega, P[3], cfg_f[1], cfg_f[2], cfg_i[1], cfg_i[2],
                                           cfg_f[3]):
        return LOOP_OPEN
    moments_at(breaks, coefs, t, M)
    ok = constrained_dynamics_kernel(theta, omega, M, P[0], P[1], P[2], P[3], P[4], cfg_f[0], cfg_i[0],
                                     hold_i[:, 0], hold_i[:, 1], hold_active, K, rhs, B, W, alpha, lam, mu)
    if not ok:
        return NUMERICAL
    for i in range(alpha.shape[0]):
        if not np.isfinite(alpha[i]):
            return NUMERICAL
    return OK


@njit(cache=True)
def _event_values(theta, omega, alpha, lam, mu, P, cfg_i, cfg_f, hold_i, hold_f, hold_active,
                  ang_i, ang_f, force, out) -> None:
    """Event functions (n_holds + 2 + n_angles,); an event fires when one falls from > 0 to ≤ 0."""
    nh = hold_i.shape[0]
    for h in range(nh):
        out[h] = 1.0
        if hold_active[h] and hold_i[h, 2]:
            ground = -mu[h] if hold_i[h, 1] == 0 else mu[h]
            out[h] = hold_f[h] * ground
    momentum_rate_kernel(theta, omega, alpha, P[0], P[1], P[2], P[3], force)
    force[1] += cfg_f[0] * np.sum(P[0])
    out[nh], out[nh + 1] = 1.0, 1.0
    if cfg_i[3]:
        if cfg_i[0]:
            out[nh], out[nh + 1] = force[1] - lam[1], lam[1]
        else:
            out[nh] = force[1]
    for a in range(ang_i.shape[0]):
        out[nh + 2 + a] = ang_f[a, 1] * (theta[ang_i[a]] - ang_f[a, 0])


@njit(cache=True)
def _taylor(theta, omega, alpha, jerk, h, th_out, om_out) -> None:
    for i in range(theta.shape[0]):
        th_out[i] = theta[i] + omega[i] * h + (0.5 * alpha[i] + jerk[i] * h / 6.0) * h * h
        om_out[i] = omega[i] + (alpha[i] + 0.5 * jerk[i] * h) * h


@njit(cache=True)
def _hermite(theta0, omega0, alpha0, theta1, omega1, alpha1, h, s, th_out, om_out) -> None:
    s2, s3 = s * s, s * s * s
    h00, h10, h01, h11 = 2 * s3 - 3 * s2 + 1, s3 - 2 * s2 + s, -2 * s3 + 3 * s2, s3 - s2
    for i in range(theta0.shape[0]):
        th_out[i] = h00 * theta0[i] + h10 * h * omega0[i] + h01 * theta1[i] + h11 * h * omega1[i]
        om_out[i] = h00 * omega0[i] + h10 * h * alpha0[i] + h01 * omega1[i] + h11 * h * alpha1[i]


@njit(cache=True)
def _rk4(t, h, theta, omega, alpha, P, cfg_i, cfg_f, breaks, coefs, hold_i, hold_active, ws,
         th_out, om_out) -> int:
    """One RK4 step of size h from (θ, θ̇) with θ̈ = alpha already known; result in th_out, om_out."""
    W, K, rhs, B, M, lam, mu = ws.W, ws.K, ws.rhs, ws.B, ws.M, ws.lam, ws.mu
    ts, os_, a2, a3, a4, o2, o3, o4 = ws.ts, ws.os, ws.a2, ws.a3, ws.a4, ws.o2, ws.o3, ws.o4
    n = theta.shape[0]
    for i in range(n):
        ts[i] = theta[i] + 0.5 * h * omega[i]
        os_[i] = omega[i] + 0.5 * h * alpha[i]
    st = _evaluate(t + 0.5 * h, ts, os_, P, cfg_i, cfg_f, breaks, coefs, hold_i, hold_active, W, K, rhs, B,
                   M, a2, lam, mu)
    if st:
        return st
    o2[:] = os_
    for i in range(n):
        ts[i] = theta[i] + 0.5 * h * o2[i]
        os_[i] = omega[i] + 0.5 * h * a2[i]
    st = _evaluate(t + 0.5 * h, ts, os_, P, cfg_i, cfg_f, breaks, coefs, hold_i, hold_active, W, K, rhs, B,
                   M, a3, lam, mu)
    if st:
        return st
    o3[:] = os_
    for i in range(n):
        ts[i] = theta[i] + h * o3[i]
        os_[i] = omega[i] + h * a3[i]
    st = _evaluate(t + h, ts, os_, P, cfg_i, cfg_f, breaks, coefs, hold_i, hold_active, W, K, rhs, B,
                   M, a4, lam, mu)
    if st:
        return st
    o4[:] = os_
    for i in range(n):
        th_out[i] = theta[i] + h / 6.0 * (omega[i] + 2.0 * o2[i] + 2.0 * o3[i] + o4[i])
        om_out[i] = omega[i] + h / 6.0 * (alpha[i] + 2.0 * a2[i] + 2.0 * a3[i] + a4[i])
    return OK


@njit(cache=True)
def _advance(method, t, h, theta, omega, alpha, jerk, P, cfg_i, cfg_f, breaks, coefs, hold_i, hold_active,
             ws, th_out, om_out) -> int:
    if method == TAYLOR:
        _taylor(theta, omega, alpha, jerk, h, th_out, om_out)
        return OK
    return _rk4(t, h, theta, omega, alpha, P, cfg_i, cfg_f, breaks, coefs, hold_i, hold_active, ws,
                th_out, om_out)


@njit(cache=True)
def _locate(event, t, h, method, theta0, omega0, alpha0, jerk, theta1, omega1, alpha1, g_start, g_end,
            P, cfg_i, cfg_f, breaks, coefs, hold_i, hold_f, hold_active, ang_i, ang_f, ws, tmp) -> float:
    """Time after t (≤ h) where event function `event` first reaches 0 on the step's interpolant."""
    th, om, al, lam, mu, g = tmp
    a, b, ga, gb, side = 0.0, h, g_start, g_end, 0
    for _ in range(100):
        tau = 0.5 * (a + b) if gb == ga else (a * gb - b * ga) / (gb - ga)
        if not (a < tau < b):
            tau = 0.5 * (a + b)
        if method == TAYLOR:
            _taylor(theta0, omega0, alpha0, jerk, tau, th, om)
        else:
            _hermite(theta0, omega0, alpha0, theta1, omega1, alpha1, h, tau / h, th, om)
        status = _evaluate(t + tau, th, om, P, cfg_i, cfg_f, breaks, coefs, hold_i, hold_active, ws.W, ws.K,
                           ws.rhs, ws.B, ws.M, al, lam, mu)
        if status != OK:
            value = -1.0
        else:
            _event_values(th, om, al, lam, mu, P, cfg_i, cfg_f, hold_i, hold_f, hold_active, ang_i, ang_f,
                          ws.force, g)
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
def _write(k, t, theta, omega, alpha, lam, mu, P, cfg_f, hold_i, hold_active, breaks, coefs, ws, out):
    o_time, o_theta, o_omega, o_alpha, o_M, o_end_M, o_lam, o_grf, o_energy, o_mu = out
    n = theta.shape[0]
    o_time[k] = t
    o_theta[k, :] = theta
    o_omega[k, :] = omega
    o_alpha[k, :] = alpha
    moments_at(breaks, coefs, t, ws.M)
    o_M[k, :] = ws.M
    o_end_M[k] = 0.0
    for h in range(hold_i.shape[0]):
        o_mu[k, h] = mu[h] if hold_active[h] else 0.0
        if hold_active[h]:
            if hold_i[h, 1] < n:
                o_M[k, hold_i[h, 1]] += mu[h]
            else:
                o_end_M[k] += mu[h]
    momentum_rate_kernel(theta, omega, alpha, P[0], P[1], P[2], P[3], ws.force)
    o_grf[k, 0] = ws.force[0]
    o_grf[k, 1] = ws.force[1] + cfg_f[0] * np.sum(P[0])
    o_lam[k, 0], o_lam[k, 1] = lam[0], lam[1]
    o_energy[k] = energy_kernel(theta, omega, P[0], P[1], P[2], P[3], P[4], cfg_f[0])


@njit(cache=True)
def run_kernel(P, cfg_i, cfg_f, breaks, coefs, hold_i, hold_f, hold_active, ang_i, ang_f,
               theta0, omega0, dt, nsteps, method, out, ev_time, ev_kind, ev_index):
    """The whole fixed-step simulation; returns (status, samples written, events recorded)."""
    n, nh = theta0.shape[0], hold_i.shape[0]
    ne = nh + 2 + ang_i.shape[0]
    ws = _workspace(n, nh)
    theta, omega = theta0.copy(), omega0.copy()
    alpha, lam, mu = np.empty(n), np.empty(2), np.empty(max(nh, 1))
    th1, om1, a1, lam1, mu1 = np.empty(n), np.empty(n), np.empty(n), np.empty(2), np.empty(max(nh, 1))
    tmp = (np.empty(n), np.empty(n), np.empty(n), np.empty(2), np.empty(max(nh, 1)), np.empty(ne))
    jerk = np.zeros(n)
    g0, g1 = np.empty(ne), np.empty(ne)
    n_ev, t = 0, 0.0
    status = _evaluate(t, theta, omega, P, cfg_i, cfg_f, breaks, coefs, hold_i, hold_active, ws.W, ws.K,
                       ws.rhs, ws.B, ws.M, alpha, lam, mu)
    if status != OK:
        return status, 0, 0
    _event_values(theta, omega, alpha, lam, mu, P, cfg_i, cfg_f, hold_i, hold_f, hold_active, ang_i, ang_f,
                  ws.force, g0)
    for h in range(nh):  # a hold whose COP is already past its pivot lets go at once
        if hold_active[h] and hold_i[h, 2] and g0[h] <= 0:
            hold_active[h] = 0
            ev_time[n_ev], ev_kind[n_ev], ev_index[n_ev] = t, EV_RELEASE, h
            n_ev += 1
    status = _evaluate(t, theta, omega, P, cfg_i, cfg_f, breaks, coefs, hold_i, hold_active, ws.W, ws.K,
                       ws.rhs, ws.B, ws.M, alpha, lam, mu)
    _event_values(theta, omega, alpha, lam, mu, P, cfg_i, cfg_f, hold_i, hold_f, hold_active, ang_i, ang_f,
                  ws.force, g0)
    _write(0, t, theta, omega, alpha, lam, mu, P, cfg_f, hold_i, hold_active, breaks, coefs, ws, out)
    if status != OK:
        return status, 1, n_ev
    if g0[nh] <= 0 or g0[nh + 1] <= 0:
        ev_time[n_ev], ev_kind[n_ev], ev_index[n_ev] = t, EV_UNLOADED, 0 if g0[nh] <= 0 else 1
        return LEFT_GROUND, 1, n_ev + 1
    for k in range(nsteps):
        t_target = (k + 1) * dt
        while True:
            h = t_target - t
            status = _advance(method, t, h, theta, omega, alpha, jerk, P, cfg_i, cfg_f, breaks, coefs, hold_i,
                              hold_active, ws, th1, om1)
            if status == OK:
                status = _evaluate(t_target, th1, om1, P, cfg_i, cfg_f, breaks, coefs, hold_i, hold_active,
                                   ws.W, ws.K, ws.rhs, ws.B, ws.M, a1, lam1, mu1)
            if status != OK:
                return status, k + 1, n_ev
            _event_values(th1, om1, a1, lam1, mu1, P, cfg_i, cfg_f, hold_i, hold_f, hold_active, ang_i,
                          ang_f, ws.force, g1)
            first, tau_first = -1, h
            for ev in range(ne):
                if g0[ev] > 0 and g1[ev] <= 0:
                    tau = _locate(ev, t, h, method, theta, omega, alpha, jerk, th1, om1, a1, g0[ev], g1[ev],
                                  P, cfg_i, cfg_f, breaks, coefs, hold_i, hold_f, hold_active, ang_i, ang_f,
                                  ws, tmp)
                    if first < 0 or tau < tau_first:
                        first, tau_first = ev, tau
            if first < 0:
                if method == TAYLOR:
                    for i in range(n):
                        jerk[i] = (a1[i] - alpha[i]) / h if h >= 0.25 * dt else 0.0
                theta[:], omega[:], alpha[:], lam[:], mu[:], g0[:] = th1, om1, a1, lam1, mu1, g1
                t = t_target
                break
            if tau_first < h:  # redo the step up to the event
                status = _advance(method, t, tau_first, theta, omega, alpha, jerk, P, cfg_i, cfg_f, breaks,
                                  coefs, hold_i, hold_active, ws, th1, om1)
                if status == OK:
                    status = _evaluate(t + tau_first, th1, om1, P, cfg_i, cfg_f, breaks, coefs, hold_i,
                                       hold_active, ws.W, ws.K, ws.rhs, ws.B, ws.M, a1, lam1, mu1)
                if status != OK:
                    return status, k + 1, n_ev
            theta[:], omega[:], alpha[:], lam[:], mu[:] = th1, om1, a1, lam1, mu1
            t = t + tau_first
            jerk[:] = 0.0
            kind = EV_RELEASE if first < nh else (EV_UNLOADED if first < nh + 2 else EV_ANGLE)
            index = first if first < nh else (first - nh if first < nh + 2 else first - nh - 2)
            ev_time[n_ev], ev_kind[n_ev], ev_index[n_ev] = t, kind, index
            n_ev += 1
            if kind != EV_RELEASE:
                _write(k + 1, t, theta, omega, alpha, lam, mu, P, cfg_f, hold_i, hold_active, breaks, coefs,
                       ws, out)
                return (LEFT_GROUND if kind == EV_UNLOADED else ANGLE_EVENT), k + 2, n_ev
            hold_active[first] = 0
            status = _evaluate(t, theta, omega, P, cfg_i, cfg_f, breaks, coefs, hold_i, hold_active, ws.W,
                               ws.K, ws.rhs, ws.B, ws.M, alpha, lam, mu)
            if status != OK:
                return status, k + 1, n_ev
            _event_values(theta, omega, alpha, lam, mu, P, cfg_i, cfg_f, hold_i, hold_f, hold_active, ang_i,
                          ang_f, ws.force, g0)
            if n_ev >= ev_time.shape[0]:
                return NUMERICAL, k + 1, n_ev
        _write(k + 1, t, theta, omega, alpha, lam, mu, P, cfg_f, hold_i, hold_active, breaks, coefs, ws, out)
    return OK, nsteps + 1, n_ev
