"""Equations of motion of an open planar chain pinned to the ground at joint 1 (thesis §4.3.2).

Derived again from the Lagrangian (thesis Eqs 4.1–4.7; the printed Eqs 4.8–4.16 are OCR-damaged),
in the conventions of `chain_model.py`: u(θ) = (−sin θ, cos θ), n(θ) = (−cos θ, −sin θ); CM of
segment i at Σ_{h<i} l_h u_h + d_i u_i + e_i n_i. With, for every segment p,

    M_{>p} = Σ_{i>p} m_i,   a_p = m_p d_p + M_{>p} l_p,   b_p = m_p e_p,

the kinetic energy T = ½ θ̇ᵀ B(θ) θ̇ and potential V = g Σ_p (a_p cos θ_p − b_p sin θ_p) give

    B_pp = m_p (d_p² + e_p²) + M_{>p} l_p² + I_p
    B_pq = l_p (a_q cos Δ + b_q sin Δ),  Δ = θ_p − θ_q,  for p < q   (B symmetric)

and, since each B_pq depends on θ_p − θ_q only, Lagrange's equation (Eq. 4.1 with Q_p = M_{p+1} − M_p,
Eq. 3.13) is B θ̈ = C with

    C_p = Σ_{q≠p} ∂B_pq/∂θ_p · θ̇_q² + g (a_p sin θ_p + b_p cos θ_p) + M_{p+1} − M_p.

(Thesis Eq. 4.15 is B with its e of the opposite sign: the thesis puts the CM at +e cos θ in x, the
contract at e·n(θ) = −e cos θ.) These are checked against an independent sympy derivation in
tests/pipeline/dynamics/test_symbolic_agreement.py.

Compiled kernels (numba, `cache=True`), all writing into caller-owned arrays (no allocation):
- `chain_coefficients_kernel(m, d, e, l, a, b)`          a_p, b_p above
- `mass_matrix_kernel(theta, m, d, e, l, I, B)`           B (n, n)
- `bias_kernel(theta, omega, moments, m, d, e, l, g, C)`  C (n,)
- `cholesky_solve_kernel(B, C, alpha)`                    α from B α = C (B is overwritten)
- `forward_dynamics_kernel(theta, omega, moments, m, d, e, l, I, g, B, C, alpha) -> bool`
"""
from __future__ import annotations

import numpy as np
from numba import njit

from pipeline.dynamics.chain_model import Chain
from pipeline.errors import GaitlabError


@njit(cache=True)
def chain_coefficients_kernel(m, d, e, l, a, b) -> None:
    """a_p = m_p d_p + (Σ_{i>p} m_i) l_p and b_p = m_p e_p."""
    above = 0.0
    for p in range(m.shape[0] - 1, -1, -1):
        a[p] = m[p] * d[p] + above * l[p]
        b[p] = m[p] * e[p]
        above += m[p]


@njit(cache=True)
def mass_matrix_kernel(theta, m, d, e, l, I, B) -> None:
    n = theta.shape[0]
    above = 0.0
    for p in range(n - 1, -1, -1):
        B[p, p] = m[p] * (d[p] * d[p] + e[p] * e[p]) + above * l[p] * l[p] + I[p]
        above += m[p]
    above = 0.0
    for q in range(n - 1, -1, -1):
        a_q = m[q] * d[q] + above * l[q]
        b_q = m[q] * e[q]
        above += m[q]
        s_q, c_q = np.sin(theta[q]), np.cos(theta[q])
        for p in range(q):
            s_p, c_p = np.sin(theta[p]), np.cos(theta[p])
            cos_pq = c_p * c_q + s_p * s_q
            sin_pq = s_p * c_q - c_p * s_q
            value = l[p] * (a_q * cos_pq + b_q * sin_pq)
            B[p, q] = value
            B[q, p] = value


@njit(cache=True)
def bias_kernel(theta, omega, moments, m, d, e, l, g, C) -> None:
    """C (n,) of B θ̈ = C: velocity (centripetal) terms + gravity + Q_p = M_{p+1} − M_p."""
    n = theta.shape[0]
    above = 0.0
    for p in range(n - 1, -1, -1):
        a_p = m[p] * d[p] + above * l[p]
        b_p = m[p] * e[p]
        above += m[p]
        C[p] = g * (a_p * np.sin(theta[p]) + b_p * np.cos(theta[p])) - moments[p]
        if p + 1 < n:
            C[p] += moments[p + 1]
    above = 0.0
    for q in range(n - 1, -1, -1):
        a_q = m[q] * d[q] + above * l[q]
        b_q = m[q] * e[q]
        above += m[q]
        s_q, c_q = np.sin(theta[q]), np.cos(theta[q])
        w_q2 = omega[q] * omega[q]
        for p in range(q):  # pair p < q
            s_p, c_p = np.sin(theta[p]), np.cos(theta[p])
            cos_pq = c_p * c_q + s_p * s_q
            sin_pq = s_p * c_q - c_p * s_q
            # dB_pq/dθ_p = l_p(−a_q sin Δ + b_q cos Δ) = −dB_pq/dθ_q, Δ = θ_p − θ_q
            slope = l[p] * (-a_q * sin_pq + b_q * cos_pq)
            C[p] += slope * w_q2
            C[q] -= slope * omega[p] * omega[p]


@njit(cache=True)
def cholesky_solve_kernel(B, C, alpha) -> bool:
    """Solve B α = C for symmetric positive-definite B (overwritten by its Cholesky factor)."""
    n = C.shape[0]
    for j in range(n):
        s = B[j, j]
        for k in range(j):
            s -= B[j, k] * B[j, k]
        if not s > 0.0:
            return False
        B[j, j] = np.sqrt(s)
        for i in range(j + 1, n):
            s = B[i, j]
            for k in range(j):
                s -= B[i, k] * B[j, k]
            B[i, j] = s / B[j, j]
    for i in range(n):
        s = C[i]
        for k in range(i):
            s -= B[i, k] * alpha[k]
        alpha[i] = s / B[i, i]
    for i in range(n - 1, -1, -1):
        s = alpha[i]
        for k in range(i + 1, n):
            s -= B[k, i] * alpha[k]
        alpha[i] = s / B[i, i]
    return True


@njit(cache=True)
def forward_dynamics_kernel(theta, omega, moments, m, d, e, l, I, g, B, C, alpha) -> bool:
    mass_matrix_kernel(theta, m, d, e, l, I, B)
    bias_kernel(theta, omega, moments, m, d, e, l, g, C)
    return cholesky_solve_kernel(B, C, alpha)


def state_vector(chain: Chain, values, name: str) -> np.ndarray:
    """`values` as a finite float array (n,), or a GaitlabError naming the parameter."""
    array = np.ascontiguousarray(values, dtype=np.float64).reshape(-1) if np.ndim(values) else None
    if array is None or array.shape[0] != chain.n:
        raise GaitlabError(f"{name}: expected {chain.n} values (one per segment/joint of "
                           f"{', '.join(chain.names)}), got {np.shape(values)}")
    if not np.all(np.isfinite(array)):
        raise GaitlabError(f"{name}: all values must be finite numbers (found NaN/inf in {array.tolist()})")
    return array


def mass_matrix(chain: Chain, theta) -> np.ndarray:
    """B(θ) (n, n) of B θ̈ = C (thesis Eq. 4.15, re-derived; see the module docstring)."""
    arrays = chain.arrays()
    B = np.empty((chain.n, chain.n))
    mass_matrix_kernel(state_vector(chain, theta, "theta"), arrays.m_kg, arrays.d_m, arrays.e_m,
                       arrays.l_m, arrays.I_kgm2, B)
    return B


def bias(chain: Chain, theta, omega, moments_Nm) -> np.ndarray:
    """C(θ, θ̇, M) (n,) of B θ̈ = C (thesis Eq. 4.16, re-derived)."""
    arrays = chain.arrays()
    C = np.empty(chain.n)
    bias_kernel(state_vector(chain, theta, "theta"), state_vector(chain, omega, "omega"),
                state_vector(chain, moments_Nm, "moments_Nm"), arrays.m_kg, arrays.d_m, arrays.e_m,
                arrays.l_m, chain.gravity_m_s2, C)
    return C


def forward_dynamics(chain: Chain, theta, omega, moments_Nm) -> np.ndarray:
    """Angular accelerations α (n,) rad/s² of the open chain for θ (rad), θ̇ (rad/s), M (N·m per joint)."""
    arrays = chain.arrays()
    B, C, alpha = np.empty((chain.n, chain.n)), np.empty(chain.n), np.empty(chain.n)
    ok = forward_dynamics_kernel(state_vector(chain, theta, "theta"), state_vector(chain, omega, "omega"),
                                 state_vector(chain, moments_Nm, "moments_Nm"), arrays.m_kg, arrays.d_m,
                                 arrays.e_m, arrays.l_m, arrays.I_kgm2, chain.gravity_m_s2, B, C, alpha)
    if not ok:
        raise GaitlabError("the chain's mass matrix is singular: a massless segment without inertia "
                           "at the free end has no defined motion; give it mass or inertia")
    return alpha
