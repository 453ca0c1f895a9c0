"""Ground reaction force from Newton's second law on the whole chain, and its decomposition.

GRF = Σ_i m_i (a_i + g ŷ) (thesis Eqs 4.17–4.20, written with vectors; Eqs 3.40–3.41 and 3.50–3.55
for Models 1–2). With two contacts (closed chain) this is the total under both feet; the trailing
foot's share is the Lagrange multiplier λ and the lead foot's the difference (thesis §5.2.4).

Decomposition (thesis §3.4.3, Eqs 3.46–3.49 and 3.56–3.61): the right-hand side of B θ̈ = C is split
into gravitational, centripetal (θ̇² terms) and muscular (joint moment) parts, C = C_G + C_C + C_M;
each part gives its own θ̈_X = B⁻¹ C_X (with the same constraints, whose multipliers split likewise),
and its own GRF_X = Σ m_i a_i(θ̈_X) with the m g term in the gravitational part and the θ̇² terms of
the CM accelerations in the centripetal part, so that GRF_G + GRF_C + GRF_M = GRF. The thesis's
discussion (§3.7) suggests reading the "gravitational" part as *structural support*: the force the
structure would exert with no motion and no muscle action.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from gaitlab.pipeline.dynamics.chain_kinematics import cm_accelerations_m_s2
from gaitlab.pipeline.dynamics.chain_model import Chain
from gaitlab.pipeline.dynamics.closed_chain import ClosedLoop, constrained_entry
from gaitlab.pipeline.dynamics.foot_constraint import Hold, validate_holds
from gaitlab.pipeline.dynamics.open_chain import chain_matrix
from gaitlab.pipeline.errors import GaitlabError


@dataclass(frozen=True)
class GRFDecomposition:
    """Each (k, 2) N (x, y); gravitational + centripetal + muscular = total."""

    gravitational_N: np.ndarray  # "structural support" (§3.7)
    centripetal_N: np.ndarray
    muscular_N: np.ndarray
    total_N: np.ndarray


def state_arrays(chain: Chain, *arrays: ArrayLike) -> list[np.ndarray]:
    """Each of `arrays` as a finite (k, n) float array (time first, one column per segment), all
    with the same k; a GaitlabError otherwise (the inputs of the GRF and inverse dynamics)."""
    out = []
    for array in arrays:
        array = np.atleast_2d(np.asarray(array, dtype=float))
        if (
            array.ndim != 2
            or array.shape[1] != chain.n
            or array.shape[0] != np.atleast_2d(arrays[0]).shape[0]
        ):
            raise GaitlabError(
                f"expected arrays of shape (k, {chain.n}) (time first, one column per "
                f"segment), got {array.shape}"
            )
        if not np.all(np.isfinite(array)):
            raise GaitlabError("kinematics contain NaN or inf; fill or trim the gaps first")
        out.append(array)
    return out


def ground_reaction_N(chain: Chain, theta: ArrayLike, omega: ArrayLike, alpha: ArrayLike) -> np.ndarray:
    """Total GRF (k, 2) N from θ, θ̇, θ̈ (k, n) (thesis Eqs 4.17–4.20)."""
    theta, omega, alpha = state_arrays(chain, theta, omega, alpha)
    a = cm_accelerations_m_s2(chain, theta, omega, alpha)
    m = chain.arrays().m_kg
    force = np.sum(m[None, :, None] * a, axis=1)
    force[:, 1] += m.sum() * chain.gravity_m_s2
    return force


def decompose(
    chain: Chain,
    theta: ArrayLike,
    omega: ArrayLike,
    moments_Nm: ArrayLike,
    *,
    loop: ClosedLoop | None = None,
    holds: Iterable[Hold] = (),
) -> GRFDecomposition:
    """Split the GRF of a state sequence θ, θ̇ (k, n) under joint moments M (k, n) into its parts.

    `moments_Nm` are the moments that act as muscles (e.g. Model 2's hip moment, thesis Eq. 3.61);
    `holds` are solved as constraints, so their moments are split among the parts like λ.
    """
    theta, omega, moments = state_arrays(chain, theta, omega, moments_Nm)
    holds = validate_holds(chain, holds)
    P, g, n = chain_matrix(chain), chain.gravity_m_s2, chain.n
    seg = np.array([h.segment for h in holds], dtype=np.int64)
    joint = np.array([h.joint for h in holds], dtype=np.int64)
    active = np.ones(len(holds), dtype=np.int64)
    size = n + 2 + len(holds)
    K, rhs, B, C, work = (
        np.empty((size, size)),
        np.empty(size),
        np.empty((n, n)),
        np.empty(n),
        np.empty((4, n)),
    )
    lam, mu = np.empty(2), np.empty(max(len(holds), 1))
    zeros = np.zeros(n)
    parts = np.empty((3, theta.shape[0], n))
    for k in range(theta.shape[0]):
        for part, (w, M, gk) in enumerate(
            ((zeros, zeros, g), (omega[k], zeros, 0.0), (zeros, moments[k], 0.0))
        ):
            alpha = parts[part, k]
            if not constrained_entry(
                theta[k],
                w,
                M,
                P,
                gk,
                int(loop is not None),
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
            ):
                raise GaitlabError(f"the equations of motion are singular at sample {k}; cannot decompose")
    m = chain.arrays().m_kg
    still = np.zeros_like(omega)

    def newton(alpha: np.ndarray, w: np.ndarray) -> np.ndarray:
        return np.sum(m[None, :, None] * cm_accelerations_m_s2(chain, theta, w, alpha), axis=1)

    gravitational = newton(parts[0], still)
    gravitational[:, 1] += m.sum() * g
    centripetal = newton(parts[1], omega)
    muscular = newton(parts[2], still)
    return GRFDecomposition(gravitational, centripetal, muscular, gravitational + centripetal + muscular)
