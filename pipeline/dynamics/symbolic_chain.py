"""Planar chain equations of motion written ONCE, generic over the number type.

The same code runs on Python floats / NumPy scalars (numerical checks, re-evaluation) and on
CasADi SX/MX symbols (the optimiser's derivatives). Only +, -, *, sin, cos and one linear solve
are used; the caller passes the maths backend (`NUMPY` or `CASADI`). The chain is the dynamics
engine's own description, `gaitlab.pipeline.dynamics.chain_model.Chain` (its parameters as tuples:
`m_kg`, `d_m`, `e_m`, `l_m`, `I_kgm2`, `gravity_m_s2`); `ChainParams` holds the same fields as
CasADi symbols, for compiled functions that take the parameters as an input (`fit.lifted`).

Derivation (thesis Eqs 4.1–4.7 Lagrangian, re-derived because Eqs 4.8–4.16 are damaged, see
../shared/reference/README.md). Conventions are those of `gaitlab.pipeline.dynamics.chain_model`:
u(θ) = (−sin θ, cos θ) is a segment's distal→proximal axis, n(θ) = (−cos θ, −sin θ) its normal,
so du/dθ = n and dn/dθ = −u. With p_1 the ground pivot,

    p_{i+1} = p_i + l_i u(θ_i),        c_i = p_i + d_i u(θ_i) + e_i n(θ_i)
    ∂c_i/∂θ_j = J_ij = l_j n(θ_j) (j < i),  d_i n(θ_i) − e_i u(θ_i) (j = i),  0 (j > i)
    ∂J_ij/∂θ_j = H_ij = −l_j u(θ_j) (j < i), −d_i u(θ_i) − e_i n(θ_i) (j = i)

Virtual work, T = Σ ½ m_i |ċ_i|² + ½ I_i ω_i², V = Σ m_i g c_i,y:

    Σ_j B_kj α_j + b_k = Q_k,  B_kj = Σ_i m_i J_ik·J_ij + I_k δ_kj,
    b_k = Σ_i m_i J_ik·(Σ_j H_ij ω_j²) + g Σ_i m_i J_ik,y,  Q_k = M_k+1 − M_k  (Eq. 3.13)

Closed chain (thesis Eqs 5.1–5.4, 5.21–5.24): the chain's far end p_{n+1} is held at a fixed
ground point: f(θ) = p_{n+1}(θ) − s = 0, with ∂f/∂θ_j = l_j n(θ_j) and
f̈ = Σ_j l_j n(θ_j) α_j − Σ_j l_j u(θ_j) ω_j². Then

    [ B   −Fᵀ ] [α]   [Q − b          ]
    [ F    0  ] [λ] = [Σ_j l_j u_j ω_j²]

and λ = (λ_x, λ_y) is the force the ground applies at the held end (thesis Eqs 5.23–5.24: the
trailing-foot GRF in double support).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import casadi
import numpy as np

Scalar = Any  # float | casadi.SX | casadi.MX
Point = tuple[Scalar, Scalar]  # (x, y)


@dataclass(frozen=True)
class Backend:
    """The maths a backend supplies: sin, cos and a dense linear solve A x = b (lists in, list out)."""

    name: str

    def sin(self, x: Scalar) -> Scalar:
        if self.name == "casadi":
            return casadi.sin(x)
        return math.sin(x) if isinstance(x, float) else np.sin(x)

    def cos(self, x: Scalar) -> Scalar:
        if self.name == "casadi":
            return casadi.cos(x)
        return math.cos(x) if isinstance(x, float) else np.cos(x)

    def solve(self, a_rows: list[list[Scalar]], b: list[Scalar]) -> list[Scalar]:
        if self.name == "casadi":
            a = casadi.vertcat(*[casadi.horzcat(*row) for row in a_rows])
            x = casadi.solve(a, casadi.vertcat(*b))
            return [x[i] for i in range(len(b))]
        solution = np.linalg.solve(np.array(a_rows, dtype=float), np.array(b, dtype=float))
        return [float(v) for v in solution]


NUMPY = Backend("numpy")
CASADI = Backend("casadi")


class ChainLike(Protocol):
    """What the equations read: a `dynamics.chain_model.Chain`, or `ChainParams` (symbols)."""

    @property
    def n(self) -> int: ...
    @property
    def gravity_m_s2(self) -> float: ...
    @property
    def m_kg(self) -> Sequence[Scalar]: ...
    @property
    def d_m(self) -> Sequence[Scalar]: ...
    @property
    def e_m(self) -> Sequence[Scalar]: ...
    @property
    def l_m(self) -> Sequence[Scalar]: ...
    @property
    def I_kgm2(self) -> Sequence[Scalar]: ...


@dataclass(frozen=True)
class ChainParams:
    """A chain's parameters as CasADi symbols (n_segments,), chain order from the ground: the
    compiled functions' parameter input (`lifted.symbolic_params`). Floats: use the `Chain`."""

    m_kg: tuple[Scalar, ...]
    d_m: tuple[Scalar, ...]
    e_m: tuple[Scalar, ...]
    l_m: tuple[Scalar, ...]
    I_kgm2: tuple[Scalar, ...]
    gravity_m_s2: float = 9.81

    @property
    def n(self) -> int:
        return len(self.m_kg)


def _u(bk: Backend, th: Scalar) -> tuple[Scalar, Scalar]:
    return (-bk.sin(th), bk.cos(th))


def _n(bk: Backend, th: Scalar) -> tuple[Scalar, Scalar]:
    return (-bk.cos(th), -bk.sin(th))


def joint_positions(
    p: ChainLike, theta: Sequence[Scalar], pivot_m: Sequence[Scalar], bk: Backend
) -> list[tuple[Scalar, Scalar]]:
    """(n+1) points p_1 … p_{n+1} (m): the pivot, each joint, then the chain's free (or held) end."""
    points = [(pivot_m[0], pivot_m[1])]
    for i in range(p.n):
        ux, uy = _u(bk, theta[i])
        x, y = points[-1]
        points.append((x + p.l_m[i] * ux, y + p.l_m[i] * uy))
    return points


def cm_positions(
    p: ChainLike, theta: Sequence[Scalar], pivot_m: Sequence[Scalar], bk: Backend
) -> list[tuple[Scalar, Scalar]]:
    """(n,) segment centres of mass c_i (m)."""
    joints = joint_positions(p, theta, pivot_m, bk)
    out = []
    for i in range(p.n):
        ux, uy = _u(bk, theta[i])
        nx, ny = _n(bk, theta[i])
        x, y = joints[i]
        out.append((x + p.d_m[i] * ux + p.e_m[i] * nx, y + p.d_m[i] * uy + p.e_m[i] * ny))
    return out


def _jacobians(
    p: ChainLike, theta: Sequence[Scalar], bk: Backend
) -> tuple[list[list[Point]], list[list[Point]], list[Point], list[Point]]:
    """J[i][j] = ∂c_i/∂θ_j and H[i][j] = ∂J_ij/∂θ_j as 2-tuples for j ≤ i (row i has i + 1 entries:
    c_i does not depend on θ_j for j > i), and u(θ_i), n(θ_i)."""
    us = [_u(bk, t) for t in theta]
    ns = [_n(bk, t) for t in theta]
    jac: list[list[Point]] = []
    hes: list[list[Point]] = []
    for i in range(p.n):
        row_j: list[Point] = []
        row_h: list[Point] = []
        for j in range(i + 1):
            if j < i:
                row_j.append((p.l_m[j] * ns[j][0], p.l_m[j] * ns[j][1]))
                row_h.append((-p.l_m[j] * us[j][0], -p.l_m[j] * us[j][1]))
            else:
                d, e = p.d_m[i], p.e_m[i]
                row_j.append((d * ns[i][0] - e * us[i][0], d * ns[i][1] - e * us[i][1]))
                row_h.append((-d * us[i][0] - e * ns[i][0], -d * us[i][1] - e * ns[i][1]))
        jac.append(row_j)
        hes.append(row_h)
    return jac, hes, us, ns


def mass_matrix_and_bias(
    p: ChainLike, theta: Sequence[Scalar], omega: Sequence[Scalar], bk: Backend
) -> tuple[list[list[Scalar]], list[Scalar]]:
    """B (n×n) and b (n,) of B α + b = Q (velocity and gravity terms in b)."""
    jac, hes, _, _ = _jacobians(p, theta, bk)
    n, g = p.n, p.gravity_m_s2
    # centripetal acceleration of each CM: Σ_j H_ij ω_j²
    acc = []
    for i in range(n):
        ax, ay = 0.0, 0.0
        for j in range(i + 1):
            hx, hy = hes[i][j]
            ax, ay = ax + hx * omega[j] ** 2, ay + hy * omega[j] ** 2
        acc.append((ax, ay))
    b_mat = [[0.0] * n for _ in range(n)]
    bias = [0.0] * n
    for k in range(n):
        for i in range(k, n):
            jx, jy = jac[i][k]
            bias[k] = bias[k] + p.m_kg[i] * (jx * acc[i][0] + jy * (acc[i][1] + g))
            for j in range(i + 1):
                ox, oy = jac[i][j]
                b_mat[k][j] = b_mat[k][j] + p.m_kg[i] * (jx * ox + jy * oy)
        b_mat[k][k] = b_mat[k][k] + p.I_kgm2[k]
    return b_mat, bias


def generalised_forces(moments_Nm: Sequence[Scalar], n: int) -> list[Scalar]:
    """Q_i = M_{i+1} − M_i (Eq. 3.13); `moments_Nm` has n entries (free end) or n+1 (a moment at the
    held end of a closed chain, e.g. the trailing-metatarsal moment of the DS model)."""
    m = list(moments_Nm) + ([0.0] if len(moments_Nm) == n else [])
    return [m[i + 1] - m[i] for i in range(n)]


def forward_dynamics_open(
    p: ChainLike, theta: Sequence[Scalar], omega: Sequence[Scalar], moments_Nm: Sequence[Scalar], bk: Backend
) -> list[Scalar]:
    """α (n,) of the open chain pinned at p_1 (thesis §4.3.2)."""
    b_mat, bias = mass_matrix_and_bias(p, theta, omega, bk)
    q = generalised_forces(moments_Nm, p.n)
    return bk.solve(b_mat, [q[k] - bias[k] for k in range(p.n)])


def end_constraint_jacobian(p: ChainLike, theta: Sequence[Scalar], bk: Backend) -> list[list[Scalar]]:
    """F (2×n) = ∂p_{n+1}/∂θ."""
    ns = [_n(bk, t) for t in theta]
    return [[p.l_m[j] * ns[j][0] for j in range(p.n)], [p.l_m[j] * ns[j][1] for j in range(p.n)]]


def forward_dynamics_closed(
    p: ChainLike, theta: Sequence[Scalar], omega: Sequence[Scalar], moments_Nm: Sequence[Scalar], bk: Backend
) -> tuple[list[Scalar], list[Scalar]]:
    """(α (n,), λ (2,)) of the chain with its far end held at a ground point (Eqs 5.4, 5.21)."""
    n = p.n
    b_mat, bias = mass_matrix_and_bias(p, theta, omega, bk)
    f = end_constraint_jacobian(p, theta, bk)
    q = generalised_forces(moments_Nm, n)
    us = [_u(bk, t) for t in theta]
    rows = [list(b_mat[k]) + [-f[0][k], -f[1][k]] for k in range(n)]
    rows += [list(f[0]) + [0.0, 0.0], list(f[1]) + [0.0, 0.0]]
    hx, hy = 0.0, 0.0
    for j in range(n):
        hx = hx + p.l_m[j] * us[j][0] * omega[j] ** 2
        hy = hy + p.l_m[j] * us[j][1] * omega[j] ** 2
    sol = bk.solve(rows, [q[k] - bias[k] for k in range(n)] + [hx, hy])
    return sol[:n], sol[n:]


def cm_accelerations(
    p: ChainLike, theta: Sequence[Scalar], omega: Sequence[Scalar], alpha: Sequence[Scalar], bk: Backend
) -> list[tuple[Scalar, Scalar]]:
    """(n,) CM accelerations a_i = Σ_j J_ij α_j + H_ij ω_j² (m/s²)."""
    jac, hes, _, _ = _jacobians(p, theta, bk)
    out = []
    for i in range(p.n):
        ax, ay = 0.0, 0.0
        for j in range(i + 1):
            ax = ax + jac[i][j][0] * alpha[j] + hes[i][j][0] * omega[j] ** 2
            ay = ay + jac[i][j][1] * alpha[j] + hes[i][j][1] * omega[j] ** 2
        out.append((ax, ay))
    return out


def total_ground_force(
    p: ChainLike,
    theta: Sequence[Scalar],
    omega: Sequence[Scalar],
    alpha: Sequence[Scalar],
    bk: Backend,
    static_mass_kg: Scalar = 0.0,
) -> tuple[Scalar, Scalar]:
    """Σ_i m_i (a_i + g ŷ) + static mass · g ŷ (N): the total ground reaction on the body
    (thesis §3.4.3, §4.3.4); `static_mass_kg` is mass resting still on the ground (a flat foot)."""
    acc = cm_accelerations(p, theta, omega, alpha, bk)
    g = p.gravity_m_s2
    fx, fy = 0.0, static_mass_kg * g
    for i in range(p.n):
        fx = fx + p.m_kg[i] * acc[i][0]
        fy = fy + p.m_kg[i] * (acc[i][1] + g)
    return fx, fy


def energy_J(
    p: ChainLike, theta: Sequence[Scalar], omega: Sequence[Scalar], pivot_m: Sequence[Scalar], bk: Backend
) -> Scalar:
    """Kinetic + potential energy (J), for conservation checks."""
    jac, _, _, _ = _jacobians(p, theta, bk)
    cms = cm_positions(p, theta, pivot_m, bk)
    total = 0.0
    for i in range(p.n):
        vx = sum(jac[i][j][0] * omega[j] for j in range(i + 1))
        vy = sum(jac[i][j][1] * omega[j] for j in range(i + 1))
        total = total + 0.5 * p.m_kg[i] * (vx * vx + vy * vy) + 0.5 * p.I_kgm2[i] * omega[i] ** 2
        total = total + p.m_kg[i] * p.gravity_m_s2 * cms[i][1]
    return total
