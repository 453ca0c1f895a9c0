"""Accelerations of one ladder phase: the open chain with held segments and, in double support, a
pinned far end, solved together (thesis Eq. 3.33 for a held segment, Eqs 5.2–5.4 for the closure).

With B θ̈ = C(θ, θ̇, M) the engine's open-chain equations (`gaitlab.pipeline.dynamics.open_chain`, thesis §4.3.2),
a held segment s (zero angular acceleration, §3.4.1 Model 2's HAT, §4.4.2 the flat foot) adds an
unknown moment μ at its holding joint j, whose generalised force is Q_j −= μ, Q_{j−1} += μ (Eq. 3.13),
and a pinned far end p_{n+1}(θ) = s adds the force λ (2,) the ground applies there, with
∂p_{n+1}/∂θ_j = l_j n(θ_j) =: F_j and f̈ = F α − Σ_j l_j u(θ_j) θ̇_j². All unknowns in one solve:

    [ B   −G   −Fᵀ ] [α]   [C              ]
    [ S    0    0  ] [μ] = [0              ]
    [ F    0    0  ] [λ]   [Σ l_j u_j θ̇_j² ]

S selects the held segments. The result is exact for the constrained system (no penalty, no
Baumgarte); `project_closed` removes the integrator's drift from the closure after each step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gaitlab.pipeline.dynamics import chain_kinematics as kin
from gaitlab.pipeline.dynamics.chain_model import Chain
from gaitlab.pipeline.dynamics.open_chain import mass_and_bias  # B and C from one compiled call
from gaitlab.pipeline.errors import GaitlabError


@dataclass(frozen=True)
class PhaseSystem:
    """The constant description of one phase in model indices (prepared once per phase)."""

    chain: Chain  # the moving sub-chain, from this phase's pivot
    segments: np.ndarray  # (ns,) model indices of the moving segments
    held: np.ndarray  # (nh,) positions (in `segments`) of held segments
    hold_joints: np.ndarray  # (nh,) positions (in `segments`) of the holding joints
    free_mask: np.ndarray  # (n_model,) which model joint moments come from the schedule
    end_joint: int  # model joint acting on the last moving segment from beyond, or −1
    closed: bool
    m: np.ndarray
    d: np.ndarray
    e: np.ndarray
    l: np.ndarray
    I: np.ndarray
    g: float


@dataclass(frozen=True)
class PhaseState:
    """Everything solved at one instant (sub-chain quantities in `segments` order)."""

    alpha_rad_s2: np.ndarray  # (n_model,) zero for segments that do not move in this phase
    moments_Nm: np.ndarray  # (n_model,) applied: the schedule's free moments + held moments
    hold_Nm: np.ndarray  # (nh,) the holding moments μ
    end_force_N: np.ndarray  # (2,) λ at the pinned far end (zeros for an open chain)
    momentum_rate_N: np.ndarray  # (2,) Σ m_i a_i of the moving segments


def make_system(chain: Chain, segments, holds, free_mask, closed: bool) -> PhaseSystem:
    """`holds`: (segment, joint) pairs in model indices; both must be in `segments`."""
    segments = np.asarray(segments, dtype=np.int64)
    sub = Chain(tuple(chain.segments[i] for i in segments), chain.gravity_m_s2)
    position = {int(s): k for k, s in enumerate(segments)}
    held = np.array([position[s] for s, _ in holds], dtype=np.int64)
    hold_joints = np.array([position[j] for _, j in holds], dtype=np.int64)
    end_joint = int(segments[-1]) + 1 if int(segments[-1]) + 1 < chain.n else -1
    arrays = sub.arrays()
    return PhaseSystem(
        sub,
        segments,
        held,
        hold_joints,
        np.asarray(free_mask, dtype=bool),
        end_joint,
        closed,
        arrays.m_kg,
        arrays.d_m,
        arrays.e_m,
        arrays.l_m,
        arrays.I_kgm2,
        chain.gravity_m_s2,
    )


def closure_jacobian(system: PhaseSystem, theta_sub: np.ndarray) -> np.ndarray:
    """F (2, ns): ∂p_{n+1}/∂θ_j = l_j n(θ_j), n = (−cos θ, −sin θ)."""
    return np.stack([-system.l * np.cos(theta_sub), -system.l * np.sin(theta_sub)])


def solve(system: PhaseSystem, theta: np.ndarray, omega: np.ndarray, moments_Nm: np.ndarray) -> PhaseState:
    """Solve the phase's accelerations, held moments and end force at one instant (model arrays)."""
    idx = system.segments
    ts, ws = np.ascontiguousarray(theta[idx]), np.ascontiguousarray(omega[idx])
    applied = np.where(system.free_mask, moments_Nm, 0.0)
    ns, nh, nc = ts.shape[0], system.held.shape[0], 2 if system.closed else 0
    B, C = mass_and_bias(system.chain, ts, ws, np.ascontiguousarray(applied[idx]))
    if system.end_joint >= 0:
        C[-1] += applied[system.end_joint]
    K = np.zeros((ns + nh + nc, ns + nh + nc))
    rhs = np.zeros(ns + nh + nc)
    K[:ns, :ns], rhs[:ns] = B, C
    for h in range(nh):
        j = system.hold_joints[h]
        K[j, ns + h] += 1.0  # −G: Q_j −= μ moves to the left as +μ
        if j >= 1:
            K[j - 1, ns + h] -= 1.0
        K[ns + h, system.held[h]] = 1.0
    if system.closed:
        F = closure_jacobian(system, ts)
        K[:ns, ns + nh :] = -F.T
        K[ns + nh :, :ns] = F
        rhs[ns + nh :] = np.array(
            [np.sum(-system.l * np.sin(ts) * ws**2), np.sum(system.l * np.cos(ts) * ws**2)]
        )
    try:
        x = np.linalg.solve(K, rhs)
    except np.linalg.LinAlgError:
        raise GaitlabError(
            "the phase's equations are singular (a massless free segment, or a "
            "closed chain at full stretch); check the segment parameters"
        ) from None
    alpha = np.zeros(theta.shape[0])
    alpha[idx] = x[:ns]
    moments = applied.copy()
    moments[idx[system.hold_joints]] = x[ns : ns + nh]
    accelerations = kin.cm_accelerations_m_s2(system.chain, ts, ws, x[:ns])[0]  # (ns, 2)
    rate = system.m @ accelerations
    end_force = x[ns + nh :] if system.closed else np.zeros(2)
    return PhaseState(alpha, moments, x[ns : ns + nh], end_force, rate)


def far_end_m(system: PhaseSystem, theta_sub: np.ndarray, origin_m: np.ndarray) -> np.ndarray:
    return origin_m + np.array([np.sum(-system.l * np.sin(theta_sub)), np.sum(system.l * np.cos(theta_sub))])


def project_closed(
    system: PhaseSystem, theta: np.ndarray, omega: np.ndarray, origin_m: np.ndarray, target_m: np.ndarray
) -> tuple[np.ndarray, np.ndarray, float]:
    """Put the far end back on `target_m` (Gauss–Newton on the non-held moving angles, to 1e-12 m)
    and remove the far end's velocity (minimum-norm correction). Returns θ, θ̇ and the residual (m)."""
    theta, omega = theta.copy(), omega.copy()
    idx = system.segments
    movable = np.setdiff1d(np.arange(idx.shape[0]), system.held)
    residual = np.inf
    for _ in range(20):
        error = far_end_m(system, theta[idx], origin_m) - target_m
        residual = float(np.hypot(*error))
        if residual < 1e-12:
            break
        F = closure_jacobian(system, theta[idx])[:, movable]
        theta[idx[movable]] -= np.linalg.lstsq(F, error, rcond=None)[0]
    F = closure_jacobian(system, theta[idx])[:, movable]
    omega[idx[movable]] -= np.linalg.lstsq(F, F @ omega[idx[movable]], rcond=None)[0]
    return theta, omega, residual
