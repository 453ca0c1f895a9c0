"""Positions, velocities and accelerations of a chain's joints and centres of mass (thesis Eqs 4.2–4.5).

Conventions of `chain_model.py`: u(θ) = (−sin θ, cos θ), n(θ) = (−cos θ, −sin θ), du/dθ = n,
dn/dθ = −u. Joint 1 is at `origin_m` (default (0, 0)); joint i+1 = joint i + l_i u_i; the CM of
segment i is joint i + d_i u_i + e_i n_i. Arrays are time first: θ, θ̇, θ̈ (k, n) → points (k, n, 2).
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import ArrayLike

from gaitlab.pipeline.dynamics.chain_model import Chain


def _axes(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    s, c = np.sin(theta), np.cos(theta)
    return np.stack([-s, c], axis=-1), np.stack([-c, -s], axis=-1)


def _as_2d(values: ArrayLike) -> np.ndarray:
    array = np.asarray(values, dtype=float)
    return array[None, :] if array.ndim == 1 else array


def joint_positions_m(chain: Chain, theta: ArrayLike, origin_m: ArrayLike = (0.0, 0.0)) -> np.ndarray:
    """Joints 1 … n+1 (k, n+1, 2) in m: joint n+1 is the chain's far (free, or pinned) end."""
    theta = _as_2d(theta)
    u, _ = _axes(theta)
    length_m = chain.arrays().l_m
    steps = np.concatenate([np.zeros_like(u[:, :1]), length_m[None, :, None] * u], axis=1)
    return np.cumsum(steps, axis=1) + np.asarray(origin_m, dtype=float)


def cm_positions_m(chain: Chain, theta: ArrayLike, origin_m: ArrayLike = (0.0, 0.0)) -> np.ndarray:
    """Centres of mass (k, n, 2) in m (thesis Eqs 4.2–4.3 with the engine's sign of e, along n(θ))."""
    theta = _as_2d(theta)
    u, n = _axes(theta)
    arrays = chain.arrays()
    joints = joint_positions_m(chain, theta, origin_m)[:, :-1]
    return joints + arrays.d_m[None, :, None] * u + arrays.e_m[None, :, None] * n


def cm_velocities_m_s(chain: Chain, theta: ArrayLike, omega: ArrayLike) -> np.ndarray:
    """CM velocities (k, n, 2) in m/s (thesis Eqs 4.4–4.5)."""
    theta, omega = _as_2d(theta), _as_2d(omega)
    u, n = _axes(theta)
    arrays = chain.arrays()
    link = arrays.l_m[None, :, None] * n * omega[..., None]
    before = np.cumsum(link, axis=1) - link  # Σ_{h<i}
    own = (arrays.d_m[None, :, None] * n - arrays.e_m[None, :, None] * u) * omega[..., None]
    return before + own


def cm_accelerations_m_s2(chain: Chain, theta: ArrayLike, omega: ArrayLike, alpha: ArrayLike) -> np.ndarray:
    """CM accelerations (k, n, 2) in m/s² (thesis Eqs 4.18, 4.20 written as vectors)."""
    theta, omega, alpha = _as_2d(theta), _as_2d(omega), _as_2d(alpha)
    u, n = _axes(theta)
    arrays = chain.arrays()
    w2 = (omega**2)[..., None]
    link = arrays.l_m[None, :, None] * (n * alpha[..., None] - u * w2)
    before = np.cumsum(link, axis=1) - link
    d, e = arrays.d_m[None, :, None], arrays.e_m[None, :, None]
    own = (d * n - e * u) * alpha[..., None] - (d * u + e * n) * w2
    return before + own


def end_point_velocity_m_s(chain: Chain, theta: ArrayLike, omega: ArrayLike) -> np.ndarray:
    """Velocity (k, 2) of the chain's far end (joint n+1)."""
    theta, omega = _as_2d(theta), _as_2d(omega)
    _, n = _axes(theta)
    return np.sum(chain.arrays().l_m[None, :, None] * n * omega[..., None], axis=1)


@njit(inline="always")
def momentum_rate_kernel(
    work: np.ndarray, omega: np.ndarray, alpha: np.ndarray, P: np.ndarray, out: np.ndarray
) -> None:
    """out (2,) = Σ_i m_i a_i, the rate of change of the chain's linear momentum (N).

    Σ_i m_i a_i = Σ_p (a_p n_p − b_p u_p) θ̈_p − (a_p u_p + b_p n_p) θ̇_p² with a_p, b_p as in open_chain;
    P (5, n) = open_chain.chain_matrix(chain); work (≥2, n) holds sin θ, cos θ in rows 0, 1 (as left
    by open_chain.mass_bias_kernel for the same state).
    """
    out[0] = 0.0
    out[1] = 0.0
    above = 0.0
    for p in range(omega.shape[0] - 1, -1, -1):
        a_p = P[0, p] * P[1, p] + above * P[3, p]
        b_p = P[0, p] * P[2, p]
        above += P[0, p]
        s, c = work[0, p], work[1, p]
        ux, uy, nx, ny = -s, c, -c, -s
        w2 = omega[p] * omega[p]
        out[0] += (a_p * nx - b_p * ux) * alpha[p] - (a_p * ux + b_p * nx) * w2
        out[1] += (a_p * ny - b_p * uy) * alpha[p] - (a_p * uy + b_p * ny) * w2
