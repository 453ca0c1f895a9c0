"""Mechanical energy of a chain (thesis Eqs 4.8–4.9, as vectors) and the power of its joint moments.

T = Σ_i ½ m_i |v_i|² + ½ I_i θ̇_i²,  V = Σ_i m_i g y_i (y = 0 at joint 1). For an unactuated chain
T + V is constant; with joint moments d(T+V)/dt = Σ_j M_j (θ̇_{j−1} − θ̇_j) (Eq. 3.13, θ̇_0 = 0:
the ground), and workless constraints (pins, loop closure, a held segment with θ̇ = 0) add nothing.
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import ArrayLike

from gaitlab.pipeline.dynamics.chain_kinematics import cm_positions_m, cm_velocities_m_s
from gaitlab.pipeline.dynamics.chain_model import Chain


@njit(inline="always")
def energy_kernel(work: np.ndarray, omega: np.ndarray, P: np.ndarray, g: float) -> float:
    """T + V (J) at one state, O(n); P (5, n) = open_chain.chain_matrix(chain); work (≥2, n) holds
    sin θ, cos θ in rows 0, 1 (as left by open_chain.mass_bias_kernel for the same state)."""
    jx, jy, vx, vy = 0.0, 0.0, 0.0, 0.0  # position / velocity of the current segment's distal joint
    total = 0.0
    for i in range(omega.shape[0]):
        m, d, e, length_m, inertia_kgm2 = P[0, i], P[1, i], P[2, i], P[3, i], P[4, i]
        s, c = work[0, i], work[1, i]
        ux, uy, nx, ny = -s, c, -c, -s
        cy = jy + d * uy + e * ny
        cvx = vx + (d * nx - e * ux) * omega[i]
        cvy = vy + (d * ny - e * uy) * omega[i]
        total += 0.5 * m * (cvx * cvx + cvy * cvy) + 0.5 * inertia_kgm2 * omega[i] * omega[i] + m * g * cy
        jx += length_m * ux
        jy += length_m * uy
        vx += length_m * nx * omega[i]
        vy += length_m * ny * omega[i]
    return total


def kinetic_energy_J(chain: Chain, theta: ArrayLike, omega: ArrayLike) -> np.ndarray:
    """T (k,) for θ, θ̇ (k, n)."""
    v = cm_velocities_m_s(chain, theta, omega)
    arrays = chain.arrays()
    omega = np.atleast_2d(np.asarray(omega, dtype=float))
    return 0.5 * np.sum(arrays.m_kg * np.sum(v**2, axis=-1) + arrays.I_kgm2 * omega**2, axis=1)


def potential_energy_J(chain: Chain, theta: ArrayLike) -> np.ndarray:
    """V (k,) with y = 0 at joint 1."""
    y = cm_positions_m(chain, theta)[..., 1]
    return chain.gravity_m_s2 * np.sum(chain.arrays().m_kg * y, axis=1)


def total_energy_J(chain: Chain, theta: ArrayLike, omega: ArrayLike) -> np.ndarray:
    return kinetic_energy_J(chain, theta, omega) + potential_energy_J(chain, theta)


def joint_power_W(theta: ArrayLike, omega: ArrayLike, joint_moments_Nm: ArrayLike) -> np.ndarray:
    """Power (k,) delivered by the joint moments: Σ_j M_j (θ̇_{j−1} − θ̇_j), θ̇_0 = 0 (Eq. 3.13)."""
    omega = np.atleast_2d(np.asarray(omega, dtype=float))
    moments = np.atleast_2d(np.asarray(joint_moments_Nm, dtype=float))
    below = np.concatenate([np.zeros_like(omega[:, :1]), omega[:, :-1]], axis=1)
    return np.sum(moments * (below - omega), axis=1)
