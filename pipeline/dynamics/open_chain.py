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

Compiled kernels (numba; only the entry points called from Python are cached, see below), all writing
into caller-owned arrays (no allocation):
- `mass_bias_kernel(theta, omega, moments, P, g, work, B, C)`   B (n, n) and C (n,) at once; P (5, n)
  = `chain_matrix(chain)` (rows m, d, e, l, I), `work` (4, n) scratch
- `ldl_solve_kernel(B, C, alpha)`                         α from B α = C (B's lower triangle is overwritten)
- `forward_dynamics_kernel(theta, omega, moments, P, g, work, B, C, alpha) -> bool`
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import ArrayLike

from gaitlab.pipeline.dynamics.chain_model import Chain
from gaitlab.pipeline.errors import GaitlabError


@njit(inline="always")
def mass_bias_kernel(
    theta: np.ndarray,
    omega: np.ndarray,
    moments: np.ndarray,
    P: np.ndarray,
    g: float,
    work: np.ndarray,
    B: np.ndarray,
    C: np.ndarray,
) -> None:
    """B (n, n) and C (n,) together, trigonometry once. P (5, n) = rows m, d, e, l, I
    (`chain_matrix`); `work` (4, n) scratch (sin, cos, a, b). Element indexing only: no array views
    in the hot path (each view costs a reference-count update)."""
    n = theta.shape[0]
    above = 0.0
    for p in range(n - 1, -1, -1):
        m, d, e, length_m = P[0, p], P[1, p], P[2, p], P[3, p]
        s, c = np.sin(theta[p]), np.cos(theta[p])
        a, b = m * d + above * length_m, m * e
        work[0, p], work[1, p], work[2, p], work[3, p] = s, c, a, b
        B[p, p] = m * (d * d + e * e) + above * length_m * length_m + P[4, p]
        C[p] = g * (a * s + b * c) - moments[p]
        if p + 1 < n:
            C[p] += moments[p + 1]
        above += m
    for q in range(n):
        s_q, c_q, a_q, b_q = work[0, q], work[1, q], work[2, q], work[3, q]
        w_q2 = omega[q] * omega[q]
        c_acc = C[q]  # C[q] accumulated in a register (a memory accumulator is a store-load chain)
        for p in range(q):  # pair p < q, Δ = θ_p − θ_q
            s_p, c_p, l_p = work[0, p], work[1, p], P[3, p]
            cos_pq = c_p * c_q + s_p * s_q
            sin_pq = s_p * c_q - c_p * s_q
            value = l_p * (a_q * cos_pq + b_q * sin_pq)
            B[p, q] = value
            B[q, p] = value
            # dB_pq/dθ_p = l_p(−a_q sin Δ + b_q cos Δ) = −dB_pq/dθ_q
            slope = l_p * (-a_q * sin_pq + b_q * cos_pq)
            C[p] += slope * w_q2
            c_acc -= slope * omega[p] * omega[p]
        C[q] = c_acc


@njit(inline="always")
def ldl_solve_kernel(B: np.ndarray, C: np.ndarray, alpha: np.ndarray, start: int = 0) -> bool:
    """Solve B α = C for symmetric positive-definite B by B = L D Lᵀ (no square roots: cheaper than
    Cholesky on the factorisation's critical path). B's lower triangle is overwritten: L below the
    diagonal (unit diagonal implied), D on it; `alpha` doubles as the scratch row L_jk·D_k.
    False if B is not positive definite (some D_j ≤ 0).

    With start > 0 only the trailing block (rows and columns start … n−1) is solved, in place, and
    α[start:] written (the flat-foot fast path: segment 0 held); rows/columns < start are untouched."""
    n = C.shape[0]
    for j in range(start, n):
        d = B[j, j]
        for k in range(start, j):
            alpha[k] = B[j, k] * B[k, k]
            d -= B[j, k] * alpha[k]
        if not d > 0.0:
            return False
        B[j, j] = d
        inverse = 1.0 / d
        for i in range(j + 1, n):
            s = B[i, j]
            for k in range(start, j):
                s -= B[i, k] * alpha[k]
            B[i, j] = s * inverse
    for i in range(start, n):  # L y = C
        s = C[i]
        for k in range(start, i):
            s -= B[i, k] * alpha[k]
        alpha[i] = s
    for i in range(start, n):
        alpha[i] /= B[i, i]
    for i in range(n - 1, start - 1, -1):  # Lᵀ α = D⁻¹ y
        s = alpha[i]
        for k in range(i + 1, n):
            s -= B[k, i] * alpha[k]
        alpha[i] = s
    return True


@njit(inline="always")
def forward_dynamics_kernel(
    theta: np.ndarray,
    omega: np.ndarray,
    moments: np.ndarray,
    P: np.ndarray,
    g: float,
    work: np.ndarray,
    B: np.ndarray,
    C: np.ndarray,
    alpha: np.ndarray,
) -> bool:
    """α from B α = C; `work` (4, n), B (n, n), C (n,) scratch; False if B is not positive definite."""
    mass_bias_kernel(theta, omega, moments, P, g, work, B, C)
    return ldl_solve_kernel(B, C, alpha)


def state_vector(chain: Chain, values: ArrayLike, name: str) -> np.ndarray:
    """`values` as a finite float array (n,), or a GaitlabError naming the parameter."""
    array = np.ascontiguousarray(values, dtype=np.float64).reshape(-1) if np.ndim(values) else None
    if array is None or array.shape[0] != chain.n:
        raise GaitlabError(
            f"{name}: expected {chain.n} values (one per segment/joint of "
            f"{', '.join(chain.names)}), got {np.shape(values)}"
        )
    if not np.all(np.isfinite(array)):
        raise GaitlabError(f"{name}: all values must be finite numbers (found NaN/inf in {array.tolist()})")
    return array


# Entry points called from Python are cached separately: a cached dispatcher's machine code cannot be
# inlined into another kernel (measured 2x slower in the integrator), so the kernels above stay
# uncached for the compiled call graph, and run_kernel (integrators.py) is cached as a whole.
_mass_bias_entry = njit(cache=True)(mass_bias_kernel.py_func)
_forward_dynamics_entry = njit(cache=True)(forward_dynamics_kernel.py_func)


def chain_matrix(chain: Chain) -> np.ndarray:
    """P (5, n): rows m_kg, d_m, e_m, l_m, I_kgm2 (the compiled kernels' chain argument)."""
    segments = chain.segments
    return np.array(
        [
            [s.m_kg for s in segments],
            [s.d_m for s in segments],
            [s.e_m for s in segments],
            [s.l_m for s in segments],
            [s.I_kgm2 for s in segments],
        ],
        dtype=np.float64,
    )


def mass_and_bias(
    chain: Chain, theta: ArrayLike, omega: ArrayLike, moments_Nm: ArrayLike
) -> tuple[np.ndarray, np.ndarray]:
    """B (n, n) and C (n,) of B θ̈ = C from one compiled call."""
    B, C = np.empty((chain.n, chain.n)), np.empty(chain.n)
    _mass_bias_entry(
        state_vector(chain, theta, "theta"),
        state_vector(chain, omega, "omega"),
        state_vector(chain, moments_Nm, "moments_Nm"),
        chain_matrix(chain),
        chain.gravity_m_s2,
        np.empty((4, chain.n)),
        B,
        C,
    )
    return B, C


def mass_matrix(chain: Chain, theta: ArrayLike) -> np.ndarray:
    """B(θ) (n, n) of B θ̈ = C (thesis Eq. 4.15, re-derived; see the module docstring)."""
    return mass_and_bias(chain, theta, np.zeros(chain.n), np.zeros(chain.n))[0]


def bias(chain: Chain, theta: ArrayLike, omega: ArrayLike, moments_Nm: ArrayLike) -> np.ndarray:
    """C(θ, θ̇, M) (n,) of B θ̈ = C (thesis Eq. 4.16, re-derived)."""
    return mass_and_bias(chain, theta, omega, moments_Nm)[1]


def forward_dynamics(chain: Chain, theta: ArrayLike, omega: ArrayLike, moments_Nm: ArrayLike) -> np.ndarray:
    """Angular accelerations α (n,) rad/s² of the open chain for θ (rad), θ̇ (rad/s), M (N·m per joint)."""
    B, C, alpha = np.empty((chain.n, chain.n)), np.empty(chain.n), np.empty(chain.n)
    ok = _forward_dynamics_entry(
        state_vector(chain, theta, "theta"),
        state_vector(chain, omega, "omega"),
        state_vector(chain, moments_Nm, "moments_Nm"),
        chain_matrix(chain),
        chain.gravity_m_s2,
        np.empty((4, chain.n)),
        B,
        C,
        alpha,
    )
    if not ok:
        raise GaitlabError(
            "the chain's mass matrix is singular: a massless segment without inertia "
            "at the free end has no defined motion; give it mass or inertia"
        )
    return alpha
