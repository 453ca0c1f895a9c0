"""The open-chain equations of motion in plain NumPy, for `scipy.integrate.solve_ivp` (benchmark baseline).

Same equations as `open_chain` (B θ̈ = C, see its docstring), written the way one would without a
compiler: vectorised NumPy over segment pairs, `np.linalg.solve`, the moments from a scipy
`CubicSpline` (not-a-knot, as MATLAB `spline`). It is also a second, independently written
implementation used in the tests.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicSpline

from gaitlab.pipeline.dynamics.chain_model import Chain


class PlainChain:
    """Precomputed constant parameters of the chain for the NumPy right-hand side."""

    def __init__(self, chain: Chain, held: Iterable[int] = ()) -> None:
        arrays = chain.arrays()
        self.n, self.g = chain.n, chain.gravity_m_s2
        m, d, e, length_m, inertia = arrays.m_kg, arrays.d_m, arrays.e_m, arrays.l_m, arrays.I_kgm2
        above = np.concatenate([np.cumsum(m[::-1])[::-1][1:], [0.0]])  # Σ_{i>p} m_i
        self.a, self.b, self.length_m = m * d + above * length_m, m * e, length_m
        self.diagonal = m * (d**2 + e**2) + above * length_m**2 + inertia
        self.upper = np.triu(np.ones((self.n, self.n), dtype=bool), 1)  # p < q
        self.free = np.array([i for i in range(self.n) if i not in set(held)])  # held: θ̈ = θ̇ = 0

    def matrices(
        self, theta: np.ndarray, omega: np.ndarray, moments: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        delta = theta[:, None] - theta[None, :]  # Δ_pq = θ_p − θ_q
        # for p < q: B_pq = l_p (a_q cos Δ + b_q sin Δ); dB_pq/dθ_p = l_p (−a_q sin Δ + b_q cos Δ)
        value = self.length_m[:, None] * (self.a[None, :] * np.cos(delta) + self.b[None, :] * np.sin(delta))
        slope = self.length_m[:, None] * (-self.a[None, :] * np.sin(delta) + self.b[None, :] * np.cos(delta))
        value, slope = np.where(self.upper, value, 0.0), np.where(self.upper, slope, 0.0)
        B = value + value.T + np.diag(self.diagonal)
        C = slope @ omega**2 - slope.T @ omega**2
        C += self.g * (self.a * np.sin(theta) + self.b * np.cos(theta))
        C += np.append(moments[1:], 0.0) - moments
        return B, C

    def rhs(self, t: float, y: np.ndarray, spline: CubicSpline | None) -> np.ndarray:
        theta, omega = y[: self.n], y[self.n :]
        moments = np.zeros(self.n) if spline is None else spline(t)
        B, C = self.matrices(theta, omega, moments)
        alpha = np.zeros(self.n)
        free = self.free
        alpha[free] = np.linalg.solve(B[np.ix_(free, free)], C[free])  # a held segment's row holds μ
        return np.concatenate([omega, alpha])


def simulate_plain(
    chain: Chain,
    theta0: ArrayLike,
    omega0: ArrayLike,
    times_s: ArrayLike | None = None,
    nodes_Nm: ArrayLike | None = None,
    *,
    duration_s: float,
    t_eval: ArrayLike | None = None,
    rtol: float = 1e-10,
    atol: float = 1e-12,
    method: str = "DOP853",
    held: Iterable[int] = (),
) -> Any:
    """solve_ivp on the plain right-hand side; returns scipy's OdeResult (y (2n, k) at t_eval).

    `held`: segments kept still (a flat foot without release): their rows are dropped from B θ̈ = C,
    which is what the engine's hold multiplier does."""
    plain = PlainChain(chain, held)
    spline = None if times_s is None else CubicSpline(times_s, nodes_Nm, axis=0, bc_type="not-a-knot")
    y0 = np.concatenate([np.asarray(theta0, dtype=float), np.asarray(omega0, dtype=float)])
    return solve_ivp(
        plain.rhs, (0.0, duration_s), y0, method=method, t_eval=t_eval, rtol=rtol, atol=atol, args=(spline,)
    )
