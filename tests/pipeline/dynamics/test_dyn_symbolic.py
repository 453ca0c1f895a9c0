"""The engine against an independent symbolic derivation (sympy, in the tests only).

The symbolic side starts from the CM positions of the contract (chain_model.py) and differentiates:
T = ½ Σ m_i |J_i q̇|² + ½ Σ I_i q̇_i², V = g Σ m_i y_i, Lagrange's equation (thesis Eq. 4.1, Eq. 5.2
for the closed chain) gives B = ∂²T/∂q̇², C = Q − ∂V/∂q + ∂T/∂q − (Σ_k ∂B/∂q_k q̇_k) q̇, and for a far
end pinned at the ground the constraint rows J_f q̈ = −J̇_f q̇. Nothing of the engine's hand-derived
a_p, b_p form is used. Parameters stay symbolic, so random chains are checked, including a zero-length
segment with a perpendicular CM offset (Model 5's HAT).
"""

from __future__ import annotations

import functools

import numpy as np
import pytest

sp = pytest.importorskip("sympy")

from gaitlab.pipeline.dynamics.chain_model import Chain, Segment  # noqa: E402
from gaitlab.pipeline.dynamics.closed_chain import close_loop, forward_dynamics_closed, make_loop  # noqa: E402
from gaitlab.pipeline.dynamics.open_chain import bias, forward_dynamics, mass_matrix  # noqa: E402


@functools.cache
def symbolic(n: int):
    q, qd = sp.symbols(f"q0:{n}"), sp.symbols(f"qd0:{n}")
    m, d, e, length, inertia = (sp.symbols(f"{name}0:{n}") for name in ("m", "d", "e", "l", "I"))
    moments, g = sp.symbols(f"M0:{n}"), sp.Symbol("g")
    x_joint, y_joint = sp.Integer(0), sp.Integer(0)
    T, V = sp.Integer(0), sp.Integer(0)
    for i in range(n):
        ux, uy, nx, ny = -sp.sin(q[i]), sp.cos(q[i]), -sp.cos(q[i]), -sp.sin(q[i])
        x_cm, y_cm = x_joint + d[i] * ux + e[i] * nx, y_joint + d[i] * uy + e[i] * ny
        vx = sum(sp.diff(x_cm, q[k]) * qd[k] for k in range(n))
        vy = sum(sp.diff(y_cm, q[k]) * qd[k] for k in range(n))
        T += m[i] * (vx**2 + vy**2) / 2 + inertia[i] * qd[i] ** 2 / 2
        V += m[i] * g * y_cm
        x_joint, y_joint = x_joint + length[i] * ux, y_joint + length[i] * uy
    qdv = sp.Matrix(qd)
    B = sp.Matrix(n, n, lambda r, c: sp.diff(T, qd[r], qd[c]))
    Bdot = sp.zeros(n, n)
    for k in range(n):
        Bdot += sp.diff(B, q[k]) * qd[k]
    Q = sp.Matrix([moments[i + 1] - moments[i] if i + 1 < n else -moments[i] for i in range(n)])
    C = Q - sp.Matrix([sp.diff(V, qi) for qi in q]) + sp.Matrix([sp.diff(T, qi) for qi in q]) - Bdot * qdv
    f = sp.Matrix([x_joint, y_joint])  # far end relative to joint 1
    Jf = f.jacobian(q)
    Jdot_qd = sp.zeros(2, 1)
    for k in range(n):
        Jdot_qd += sp.diff(Jf, q[k]) * qd[k] * qdv
    args = (q, qd, moments, m, d, e, length, inertia, g)
    return (
        sp.lambdify(args, B, "numpy"),
        sp.lambdify(args, C, "numpy"),
        sp.lambdify(args, Jf, "numpy"),
        sp.lambdify(args, Jdot_qd, "numpy"),
    )


def random_chain(rng, n: int, zero_length: int | None = None) -> Chain:
    segments = []
    for i in range(n):
        length = 0.0 if i == zero_length else rng.uniform(0.1, 0.6)
        offset = rng.uniform(0.2, 0.4) if i == zero_length else rng.uniform(-0.05, 0.05)
        segments.append(
            Segment(
                f"s{i}",
                rng.uniform(0.5, 60.0),
                rng.uniform(0.0, 0.4),
                offset,
                length,
                rng.uniform(0.005, 10.0),
            )
        )
    return Chain(tuple(segments), gravity_m_s2=rng.uniform(9.7, 9.9))


def numeric_args(chain: Chain, theta, omega, moments):
    a = chain.arrays()
    return (
        tuple(theta),
        tuple(omega),
        tuple(moments),
        tuple(a.m_kg),
        tuple(a.d_m),
        tuple(a.e_m),
        tuple(a.l_m),
        tuple(a.I_kgm2),
        chain.gravity_m_s2,
    )


CASES = [(2, None), (3, None), (4, 2), (7, 3)]


@pytest.mark.parametrize("n, zero_length", CASES)
def test_open_chain_matches_sympy(n, zero_length):
    B_sym, C_sym, _, _ = symbolic(n)
    rng = np.random.default_rng(100 + n)
    for _ in range(5):
        chain = random_chain(rng, n, zero_length)
        theta, omega, moments = rng.uniform(-np.pi, np.pi, n), rng.uniform(-6, 6, n), rng.uniform(-80, 80, n)
        args = numeric_args(chain, theta, omega, moments)
        B, C = np.asarray(B_sym(*args), dtype=float), np.asarray(C_sym(*args), dtype=float).ravel()
        assert np.max(np.abs(mass_matrix(chain, theta) - B)) <= 1e-9 * max(1.0, np.abs(B).max())
        assert np.max(np.abs(bias(chain, theta, omega, moments) - C)) <= 1e-9 * max(1.0, np.abs(C).max())
        alpha = np.linalg.solve(B, C)
        engine = forward_dynamics(chain, theta, omega, moments)
        assert np.max(np.abs(engine - alpha)) <= 1e-9 * max(1.0, np.abs(alpha).max())


@pytest.mark.parametrize("n, zero_length", [(3, None), (4, 2), (7, 3)])
def test_closed_chain_matches_sympy(n, zero_length):
    B_sym, C_sym, J_sym, Jdot_sym = symbolic(n)
    rng = np.random.default_rng(200 + n)
    checked = 0
    while checked < 4:
        chain = random_chain(rng, n, zero_length)
        theta = rng.uniform(-1.2, 1.2, n)
        dependent = tuple(i for i in range(n) if i != zero_length)[-2:]
        loop = make_loop(chain, theta, dependent=dependent)  # far end pinned where θ puts it
        omega = rng.uniform(-3, 3, n)
        theta, omega = close_loop(chain, theta, omega, loop)  # dependent velocities satisfy J θ̇ = 0
        moments = rng.uniform(-80, 80, n)
        args = numeric_args(chain, theta, omega, moments)
        B, C = np.asarray(B_sym(*args), dtype=float), np.asarray(C_sym(*args), dtype=float).ravel()
        J, Jdot = np.asarray(J_sym(*args), dtype=float), np.asarray(Jdot_sym(*args), dtype=float).ravel()
        if np.linalg.cond(J[:, list(loop.dependent)]) > 1e6:
            continue  # a nearly stretched dependent pair
        assert np.max(np.abs(J @ omega)) < 1e-12
        K = np.block([[B, -J.T], [J, np.zeros((2, 2))]])
        solution = np.linalg.solve(K, np.concatenate([C, -Jdot]))
        alpha, force = forward_dynamics_closed(chain, theta, omega, moments)
        scale = max(1.0, np.abs(solution).max())
        assert np.max(np.abs(alpha - solution[:n])) <= 1e-9 * scale
        assert np.max(np.abs(force - solution[n:])) <= 1e-9 * scale
        checked += 1
