"""Planar Newton–Euler inverse dynamics of a chain: kinematics (+ external forces) → joint moments.

Used to check forward simulations (thesis §3.5) and to give experimental joint moments. Segment i
(0-based) has F_i, the force ON it FROM segment i−1 (or the ground) at its distal joint p_i, and
−F_{i+1} at its proximal joint p_{i+1}; joint moments follow the contract (Eq. 3.13): M_i turns
segment i−1 anticlockwise and segment i clockwise, so segment i feels −M_i + M_{i+1}. Newton and
Euler about the CM c_i:

    F_i − F_{i+1} = m_i (a_i + g ŷ)
    I_i θ̈_i = −M_i + M_{i+1} + (p_i − c_i) × F_i − (p_{i+1} − c_i) × F_{i+1}      (× : planar cross)

Top-down (default): start at the free end (F_{n+1} = −end_force, M_{n+1} = end_moment, both 0 for an
open chain) and return M_1 … M_n (M_1 = minus the ground's moment on segment 1 about joint 1).
Bottom-up (grf_N given): the measured GRF acts on segment 1 at `cop` (relative to joint 1; default at
joint 1), i.e. F_1 = GRF and M_1 = −(cop − p_1) × GRF, and the recursion climbs the chain (the
standard gait-lab order: foot, shank, thigh, …).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from gaitlab.pipeline.dynamics.chain_kinematics import (
    cm_accelerations_m_s2,
    cm_positions_m,
    joint_positions_m,
)
from gaitlab.pipeline.dynamics.chain_model import Chain
from gaitlab.pipeline.dynamics.grf import state_arrays
from gaitlab.pipeline.errors import GaitlabError


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _forces(chain: Chain, name: str, value: ArrayLike, k: int) -> np.ndarray:
    array = np.asarray(value, dtype=float)
    array = np.broadcast_to(array, (k, 2)) if array.shape in ((2,), (1, 2)) else array
    if array.shape != (k, 2) or not np.all(np.isfinite(array)):
        raise GaitlabError(
            f"{name}: expected finite values of shape ({k}, 2) (x, y per sample), got {array.shape}"
        )
    return array


def joint_moments_Nm(
    chain: Chain,
    theta: ArrayLike,
    omega: ArrayLike,
    alpha: ArrayLike,
    grf_N: ArrayLike | None = None,
    cop: ArrayLike | None = None,
    *,
    end_force_N: ArrayLike | None = None,
    end_moment_Nm: ArrayLike | None = None,
) -> np.ndarray:
    """Joint moments M_1 … M_n (k, n) N·m from θ, θ̇, θ̈ (k, n) (see the module docstring)."""
    theta, omega, alpha = state_arrays(chain, theta, omega, alpha)
    k, n = theta.shape
    arrays = chain.arrays()
    joints = joint_positions_m(chain, theta)  # (k, n+1, 2)
    cms = cm_positions_m(chain, theta)  # (k, n, 2)
    net = arrays.m_kg[None, :, None] * cm_accelerations_m_s2(chain, theta, omega, alpha)
    net[..., 1] += arrays.m_kg[None, :] * chain.gravity_m_s2  # m_i (a_i + g ŷ)
    inertia = arrays.I_kgm2[None, :] * alpha
    moments = np.empty((k, n))
    if grf_N is None:
        if cop is not None:
            raise GaitlabError("cop is given without grf_N; give both (bottom-up) or neither (top-down)")
        force = -_forces(chain, "end_force_N", (0.0, 0.0) if end_force_N is None else end_force_N, k)
        moment = np.zeros(k) if end_moment_Nm is None else np.asarray(end_moment_Nm, dtype=float).reshape(k)
        for i in range(n - 1, -1, -1):  # force = F_{i+1}, moment = M_{i+1}
            below = force + net[:, i]
            moment = (
                moment
                + _cross(joints[:, i] - cms[:, i], below)
                - _cross(joints[:, i + 1] - cms[:, i], force)
                - inertia[:, i]
            )
            moments[:, i], force = moment, below
        return moments
    force = _forces(chain, "grf_N", grf_N, k).copy()
    offset = np.zeros((k, 2)) if cop is None else _forces(chain, "cop", cop, k) - joints[:, 0]
    moment = -_cross(offset, force)
    for i in range(n):  # force = F_i, moment = M_i
        moments[:, i] = moment
        above = force - net[:, i]
        moment = (
            moment
            - _cross(joints[:, i] - cms[:, i], force)
            + _cross(joints[:, i + 1] - cms[:, i], above)
            + inertia[:, i]
        )
        force = above
    return moments
