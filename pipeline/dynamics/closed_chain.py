"""Closed chains and held segments by Lagrange multipliers (thesis §5.2, Eqs 5.1–5.4, 5.21–5.24).

The far end of the chain (joint n+1) is pinned to the ground at `end_m` (relative to joint 1):
f(θ) = Σ_i l_i u(θ_i) − end_m = 0 (2 equations; thesis Eqs 5.5–5.6). With J = ∂f/∂θ (2, n), column
i = l_i n(θ_i), and f̈ = J θ̈ − Σ_i l_i u_i θ̇_i² = 0, Lagrange's equation with multipliers (Eq. 5.2)
becomes the linear system (Eq. 5.4 / 5.21, re-derived)

    [ B   −Jᵀ  −H ] [θ̈]   [ C              ]
    [ J    0    0 ] [λ ] = [ Σ l_i u_i θ̇_i² ]
    [ Hᵀ*  0    0 ] [μ ]   [ 0              ]

λ (2,) is the force of the ground ON the chain's far end: the GRF under the trailing foot (Eqs
5.22–5.24). Each *held* segment k (`foot_constraint.Hold`, thesis §4.4.2) adds one row θ̈_k = 0 and
one unknown moment μ at its holding joint j, whose generalised force is H = e_{j−1} − e_j (like M_j,
Eq. 3.13).

Drift: the thesis integrates the n − 2 independent angles and solves the two dependent ones from the
loop closure (§5.2.1, §5.2.3). We do the same (coordinate partitioning): at every evaluation the two
dependent segments' angles are solved in closed form from the closure (two-link triangle, the branch
fixed by the initial configuration) and their velocities from J θ̇ = 0, so the loop is closed to
rounding error (~1e-15 m) at every stage of every step; no Baumgarte stabilisation.

Compiled kernels: `close_loop_kernel`, `lu_solve_kernel`, `constrained_dynamics_kernel`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import ArrayLike

from gaitlab.pipeline.dynamics.chain_model import Chain
from gaitlab.pipeline.dynamics.foot_constraint import Hold
from gaitlab.pipeline.dynamics.open_chain import (
    chain_matrix,
    ldl_solve_kernel,
    mass_and_bias,
    mass_bias_kernel,
    state_vector,
)
from gaitlab.pipeline.errors import GaitlabError


@dataclass(frozen=True)
class ClosedLoop:
    """The far end (joint n+1) pinned at `end_m` (x, y relative to joint 1); two dependent segments."""

    end_m: tuple[float, float]
    dependent: tuple[int, int]  # 0-based indices of the segments solved from the closure
    branch: float = 1.0  # +1 / −1: the triangle solution at θ0 (later: the current side)


@njit
def close_loop_kernel(
    theta: np.ndarray,
    omega: np.ndarray,
    P: np.ndarray,
    end_x: float,
    end_y: float,
    dep_a: int,
    dep_b: int,
    branch: float,
) -> bool:
    """Solve θ_a, θ_b, θ̇_a, θ̇_b in place from the closure; False if the loop cannot close.
    P (5, n) = open_chain.chain_matrix(chain) (only the lengths, row 3, are used)."""
    rx, ry = end_x, end_y
    wx, wy = 0.0, 0.0
    for i in range(theta.shape[0]):
        if i != dep_a and i != dep_b:
            s, c = np.sin(theta[i]), np.cos(theta[i])
            li = P[3, i]
            rx += li * s  # R = end − Σ l_i u_i,  u = (−s, c)
            ry -= li * c
            wx += li * c * omega[i]  # W = −Σ l_i n_i θ̇_i,  n = (−c, −s)
            wy += li * s * omega[i]
    la, lb = P[3, dep_a], P[3, dep_b]
    r = np.sqrt(rx * rx + ry * ry)
    if r > la + lb + 1e-12 or r < abs(la - lb) - 1e-12 or r == 0.0:
        return False
    cos_beta = (la * la + r * r - lb * lb) / (2.0 * la * r)
    cos_beta = min(1.0, max(-1.0, cos_beta))
    # the triangle's side: the current θ_a's, so a motion carried through the stretched pair continues
    # on the other branch; the initial configuration's branch only when the current one is ambiguous
    side = rx * np.cos(theta[dep_a]) + ry * np.sin(theta[dep_a])  # R × u_a
    if abs(side) > 1e-9 * la * r:
        branch = 1.0 if side > 0 else -1.0
    theta_a = np.arctan2(-rx, ry) + branch * np.arccos(cos_beta)
    theta_a += 2.0 * np.pi * np.round((theta[dep_a] - theta_a) / (2.0 * np.pi))
    ux, uy = -np.sin(theta_a), np.cos(theta_a)
    theta_b = np.arctan2(-(rx - la * ux), ry - la * uy)
    theta_b += 2.0 * np.pi * np.round((theta[dep_b] - theta_b) / (2.0 * np.pi))
    theta[dep_a], theta[dep_b] = theta_a, theta_b
    # [la n_a  lb n_b] [θ̇_a θ̇_b]ᵀ = W
    nax, nay = -np.cos(theta_a), -np.sin(theta_a)
    nbx, nby = -np.cos(theta_b), -np.sin(theta_b)
    det = la * lb * (nax * nby - nay * nbx)
    if abs(det) < 1e-9 * la * lb:  # the dependent pair is fully stretched: θ̇ undefined
        return False
    omega[dep_a] = (wx * lb * nby - wy * lb * nbx) / det
    omega[dep_b] = (la * nax * wy - la * nay * wx) / det
    return True


@njit
def lu_solve_kernel(K: np.ndarray, rhs: np.ndarray, size: int) -> bool:
    """Solve K[:size, :size] x = rhs[:size] in place (x in rhs) by Gaussian elimination, partial pivoting."""
    scale = 0.0
    for i in range(size):
        for j in range(size):
            scale = max(scale, abs(K[i, j]))
    for col in range(size):
        pivot = col
        for row in range(col + 1, size):
            if abs(K[row, col]) > abs(K[pivot, col]):
                pivot = row
        if not abs(K[pivot, col]) > 1e-13 * scale:
            return False
        if pivot != col:
            for j in range(size):
                K[col, j], K[pivot, j] = K[pivot, j], K[col, j]
            rhs[col], rhs[pivot] = rhs[pivot], rhs[col]
        for row in range(col + 1, size):
            factor = K[row, col] / K[col, col]
            if factor != 0.0:
                for j in range(col, size):
                    K[row, j] -= factor * K[col, j]
                rhs[row] -= factor * rhs[col]
    for row in range(size - 1, -1, -1):
        s = rhs[row]
        for j in range(row + 1, size):
            s -= K[row, j] * rhs[j]
        rhs[row] = s / K[row, row]
    return True


@njit(inline="always")
def ground_hold_count(hold_joint: np.ndarray, hold_active: np.ndarray) -> int:
    """The number of active holds if all are at joint 0 (the ground pivot, holding segment 0),
    else −1 (a hold at an internal joint)."""
    count = 0
    for h in range(hold_joint.shape[0]):
        if hold_active[h]:
            if hold_joint[h] != 0:
                return -1
            count += 1
    return count


@njit(inline="always")
def held_at_ground_kernel(
    B: np.ndarray, C: np.ndarray, hold_active: np.ndarray, rhs: np.ndarray, alpha: np.ndarray, mu: np.ndarray
) -> bool:
    """Fast path: an open chain whose only held segment is the first, held by the ground pivot
    (joint 0: the flat foot). Then −H = e_0, so μ appears in row 0 only: the other rows form the
    smaller SPD system B[1:, 1:] α[1:] = C[1:] (LDLᵀ in place), α_0 = 0 and μ = C_0 − B_0·α.
    (`rhs` is unused; kept for a stable signature.)"""
    n = C.shape[0]
    if not ldl_solve_kernel(B, C, alpha, 1):
        return False
    alpha[0] = 0.0
    value = C[0]
    for j in range(1, n):
        value -= B[0, j] * alpha[j]
    for h in range(hold_active.shape[0]):
        if hold_active[h]:
            mu[h] = value
    return True


@njit(inline="always")
def constrained_dynamics_kernel(
    theta: np.ndarray,
    omega: np.ndarray,
    moments: np.ndarray,
    P: np.ndarray,
    g: float,
    closed: int,
    hold_seg: np.ndarray,
    hold_joint: np.ndarray,
    hold_active: np.ndarray,
    work: np.ndarray,
    K: np.ndarray,
    rhs: np.ndarray,
    B: np.ndarray,
    C: np.ndarray,
    alpha: np.ndarray,
    lam: np.ndarray,
    mu: np.ndarray,
) -> bool:
    """α (n,), λ (2,) (0 if open) and hold moments μ (n_holds,) (0 if inactive); False if singular.

    Scratch: work (4, n), K (n+2+n_holds, same), rhs (n+2+n_holds,), B (n, n), C (n,).
    Inlined into its callers (the open-chain fast paths are small); the general KKT system is solved
    out of line by `_kkt_kernel`."""
    mass_bias_kernel(theta, omega, moments, P, g, work, B, C)
    n_active = 0
    for h in range(hold_seg.shape[0]):
        mu[h] = 0.0
        n_active += hold_active[h]
    lam[0] = 0.0
    lam[1] = 0.0
    if not closed and n_active == 0:
        return ldl_solve_kernel(B, C, alpha)
    if not closed and ground_hold_count(hold_joint, hold_active) == 1:
        return held_at_ground_kernel(B, C, hold_active, rhs, alpha, mu)
    return _kkt_kernel(
        theta,
        omega,
        P,
        closed,
        hold_seg,
        hold_joint,
        hold_active,
        n_active,
        work,
        K,
        rhs,
        B,
        C,
        alpha,
        lam,
        mu,
    )


@njit
def _kkt_kernel(
    theta: np.ndarray,
    omega: np.ndarray,
    P: np.ndarray,
    closed: int,
    hold_seg: np.ndarray,
    hold_joint: np.ndarray,
    hold_active: np.ndarray,
    n_active: int,
    work: np.ndarray,
    K: np.ndarray,
    rhs: np.ndarray,
    B: np.ndarray,
    C: np.ndarray,
    alpha: np.ndarray,
    lam: np.ndarray,
    mu: np.ndarray,
) -> bool:
    """The bordered system of the module docstring (closure rows and/or hold rows), by LU."""
    n = theta.shape[0]
    size = n + 2 * closed + n_active
    K[:size, :size] = 0.0
    for i in range(n):  # element copies, not slice assignments: those may allocate, and the
        rhs[i] = C[i]  # integrator compiles this without numba's runtime (integrators._integrate)
        for j in range(n):
            K[i, j] = B[i, j]
    row = n
    if closed:
        rhs[n], rhs[n + 1] = 0.0, 0.0
        for i in range(n):
            s, c, li = work[0, i], work[1, i], P[3, i]
            K[i, n], K[i, n + 1] = li * c, li * s  # −Jᵀ, J column i = l_i (−c, −s)
            K[n, i], K[n + 1, i] = -li * c, -li * s
            w2 = omega[i] * omega[i]
            rhs[n] += -li * s * w2
            rhs[n + 1] += li * c * w2
        row = n + 2
    for h in range(hold_seg.shape[0]):
        if hold_active[h]:
            j = hold_joint[h]
            if j >= 1:
                K[j - 1, row] = -1.0  # −H, H = e_{j−1} − e_j
            if j < n:
                K[j, row] = 1.0
            K[row, hold_seg[h]] = 1.0
            rhs[row] = 0.0
            row += 1
    if not lu_solve_kernel(K, rhs, size):
        return False
    for i in range(n):
        alpha[i] = rhs[i]
    row = n
    if closed:
        lam[0], lam[1] = rhs[n], rhs[n + 1]
        row = n + 2
    for h in range(hold_seg.shape[0]):
        if hold_active[h]:
            mu[h] = rhs[row]
            alpha[hold_seg[h]] = 0.0  # exactly, not to rounding: the held angle must not creep
            row += 1
    return True


_close_loop_entry = njit(cache=True)(close_loop_kernel.py_func)
constrained_entry = njit(cache=True)(constrained_dynamics_kernel.py_func)


def loop_closure_error_m(chain: Chain, theta: ArrayLike, end_m: ArrayLike) -> np.ndarray:
    """|Σ l_i u_i − end_m| (k,) in m for θ (k, n) or (n,)."""
    theta = np.atleast_2d(np.asarray(theta, dtype=float))
    length_m = chain.arrays().l_m
    end = np.stack(
        [np.sum(-length_m * np.sin(theta), axis=1), np.sum(length_m * np.cos(theta), axis=1)], axis=1
    )
    return np.linalg.norm(end - np.asarray(end_m, dtype=float), axis=1)


def make_loop(
    chain: Chain, theta0: ArrayLike, end_m: ArrayLike | None = None, dependent: tuple[int, int] | None = None
) -> ClosedLoop:
    """A ClosedLoop for a chain starting at θ0: far end at `end_m` (default: where θ0 puts it),
    dependent segments (default the last two), branch taken from θ0."""
    theta0 = state_vector(chain, theta0, "theta0")
    length_m = chain.arrays().l_m
    dep = (chain.n - 2, chain.n - 1) if dependent is None else tuple(int(i) for i in dependent)
    if chain.n < 3 or len(dep) != 2 or dep[0] == dep[1] or not all(0 <= i < chain.n for i in dep):
        raise GaitlabError(
            f"closed chain: need >= 3 segments and two different dependent segments "
            f"among 0..{chain.n - 1}; got dependent={dependent} for {chain.n} segments"
        )
    if min(length_m[dep[0]], length_m[dep[1]]) <= 0:
        raise GaitlabError(
            f"closed chain: the dependent segments {chain.names[dep[0]]!r} and "
            f"{chain.names[dep[1]]!r} must have length > 0"
        )
    end = (
        np.array([np.sum(-length_m * np.sin(theta0)), np.sum(length_m * np.cos(theta0))])
        if end_m is None
        else np.asarray(end_m, dtype=float).reshape(2)
    )
    if not np.all(np.isfinite(end)):
        raise GaitlabError("closed chain: end_m must be two finite numbers (x, y in m)")
    ua = np.array([-np.sin(theta0[dep[0]]), np.cos(theta0[dep[0]])])
    others = [i for i in range(chain.n) if i not in dep]
    R = end - np.array(
        [
            np.sum(-length_m[others] * np.sin(theta0[others])),
            np.sum(length_m[others] * np.cos(theta0[others])),
        ]
    )
    branch = 1.0 if R[0] * ua[1] - R[1] * ua[0] >= 0 else -1.0
    return ClosedLoop((float(end[0]), float(end[1])), (int(dep[0]), int(dep[1])), branch)


def close_loop(
    chain: Chain, theta: ArrayLike, omega: ArrayLike, loop: ClosedLoop
) -> tuple[np.ndarray, np.ndarray]:
    """θ, θ̇ (n,) with the dependent segments solved from the closure; GaitlabError if it cannot close."""
    theta = state_vector(chain, theta, "theta").copy()
    omega = state_vector(chain, omega, "omega").copy()
    a, b = loop.dependent
    if not _close_loop_entry(
        theta, omega, chain_matrix(chain), loop.end_m[0], loop.end_m[1], a, b, loop.branch
    ):
        raise GaitlabError(
            f"closed chain cannot close: with these angles the far end cannot reach "
            f"{loop.end_m} m (segments {chain.names[a]!r} and {chain.names[b]!r} are too "
            "short, or fully stretched); check the initial angles and the end position"
        )
    return theta, omega


def forward_dynamics_closed(
    chain: Chain,
    theta: ArrayLike,
    omega: ArrayLike,
    moments_Nm: ArrayLike,
    *,
    end_constraint: str = "point",
    holds: Sequence[Hold] = (),
) -> tuple[np.ndarray, np.ndarray]:
    """α (n,) and the constraint force λ (2,) N on the far end for a chain with both ends pinned.

    The state must satisfy the closure (J θ̇ = 0 for the velocities); `holds` are
    `foot_constraint.Hold`s. The lead foot's share of the GRF is the total (grf.ground_reaction_N)
    minus λ (thesis §5.2.4).
    """
    if end_constraint != "point":
        raise GaitlabError(f"end_constraint {end_constraint!r} is not supported; use 'point'")
    alpha, lam, _ = constrained_dynamics(chain, theta, omega, moments_Nm, closed=True, holds=holds)
    return alpha, lam


def constrained_dynamics(
    chain: Chain,
    theta: ArrayLike,
    omega: ArrayLike,
    moments_Nm: ArrayLike,
    *,
    closed: bool,
    holds: Sequence[Hold] = (),
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(α (n,), λ (2,), μ (n_holds,)) for the open or closed chain with held segments."""
    theta = state_vector(chain, theta, "theta")
    omega = state_vector(chain, omega, "omega")
    moments = state_vector(chain, moments_Nm, "moments_Nm")
    seg = np.array([h.segment for h in holds], dtype=np.int64)
    work = np.empty((4, chain.n))
    joint = np.array([h.joint for h in holds], dtype=np.int64)
    active = np.ones(len(holds), dtype=np.int64)
    size = chain.n + 2 + len(holds)
    K, rhs = np.empty((size, size)), np.empty(size)
    B, C = np.empty((chain.n, chain.n)), np.empty(chain.n)
    alpha, lam, mu = np.empty(chain.n), np.empty(2), np.empty(len(holds))
    ok = constrained_entry(
        theta,
        omega,
        moments,
        chain_matrix(chain),
        chain.gravity_m_s2,
        int(closed),
        seg,
        joint,
        active,
        work,
        K,
        rhs,
        B,
        C,
        alpha,
        lam,
        mu,
    )
    if not ok:
        raise GaitlabError(
            "the constrained equations of motion are singular here (a dependent pair "
            "fully stretched, or massless segments left free); change the configuration"
        )
    return alpha, lam, mu


def impact_velocities(
    chain: Chain, theta: ArrayLike, omega: ArrayLike, held: tuple[int, ...], closed: bool
) -> np.ndarray:
    """θ̇ (n,) just after a plastic impact that stops the `held` segments (and keeps the far end
    pinned if `closed`): the impulses act only through those constraints, B (θ̇⁺ − θ̇⁻) = Aᵀ ν with
    A θ̇⁺ = 0 (rows e_k for each held segment, the closure Jacobian J = [l_i n_i] if closed), i.e. the
    projection of θ̇⁻ onto the constraints in the mass metric; the kinetic energy can only drop.
    Solved as one saddle-point system, so a massless segment (the trailing toe) is allowed."""
    theta = state_vector(chain, theta, "theta")
    omega = state_vector(chain, omega, "omega")
    length_m = chain.arrays().l_m
    rows = [np.eye(chain.n)[k] for k in held]
    if closed:
        rows += [-length_m * np.cos(theta), -length_m * np.sin(theta)]
    if not rows:
        return omega.copy()
    A = np.array(rows)
    B, _ = mass_and_bias(chain, theta, omega, np.zeros(chain.n))
    K = np.block([[B, -A.T], [A, np.zeros((A.shape[0], A.shape[0]))]])
    try:
        solution = np.linalg.solve(K, np.concatenate([B @ omega, np.zeros(A.shape[0])]))
    except np.linalg.LinAlgError:
        raise GaitlabError(
            "impact: the constraints after the event leave a massless segment free or are "
            "redundant; check the phase's holds and closure"
        ) from None
    return solution[: chain.n]
