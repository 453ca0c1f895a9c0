"""The generic chain equations against an independent sympy Lagrangian, physics and the engine."""

from __future__ import annotations

import numpy as np
import pytest

from gaitlab.pipeline.dynamics import closed_chain as closed
from gaitlab.pipeline.dynamics import open_chain as engine
from gaitlab.pipeline.dynamics import symbolic_chain as sc
from gaitlab.pipeline.dynamics.chain_model import Chain, Segment

RNG = np.random.default_rng(4)


def chain_of(m, d, e, length, inertia) -> Chain:
    """The engine's own chain description (what the equations read)."""
    return Chain(
        tuple(
            Segment(f"s{i}", *map(float, row))
            for i, row in enumerate(zip(m, d, e, length, inertia, strict=True))
        )
    )


def random_params(n: int) -> Chain:
    return chain_of(
        RNG.uniform(0.5, 10, n),
        RNG.uniform(0.0, 0.4, n),
        RNG.uniform(-0.3, 0.3, n),
        RNG.uniform(0.1, 0.5, n),
        RNG.uniform(0.01, 0.5, n),
    )


def sympy_forward(p: Chain, theta, omega, moments):
    """Euler–Lagrange equations of T − V derived symbolically, independent of symbolic_chain."""
    sp = pytest.importorskip("sympy")
    n = p.n
    t = sp.Symbol("t")
    q = [sp.Function(f"q{i}")(t) for i in range(n)]
    x, y = sp.Integer(0), sp.Integer(0)
    T, V = 0, 0
    for i in range(n):
        cx = x - p.d_m[i] * sp.sin(q[i]) - p.e_m[i] * sp.cos(q[i])
        cy = y + p.d_m[i] * sp.cos(q[i]) - p.e_m[i] * sp.sin(q[i])
        T += sp.Rational(1, 2) * p.m_kg[i] * (sp.diff(cx, t) ** 2 + sp.diff(cy, t) ** 2)
        T += sp.Rational(1, 2) * p.I_kgm2[i] * sp.diff(q[i], t) ** 2
        V += p.m_kg[i] * p.gravity_m_s2 * cy
        x, y = x - p.l_m[i] * sp.sin(q[i]), y + p.l_m[i] * sp.cos(q[i])
    L = T - V
    m = list(moments) + [0.0]
    eqs = [sp.diff(sp.diff(L, sp.diff(q[k], t)), t) - sp.diff(L, q[k]) - (m[k + 1] - m[k]) for k in range(n)]
    a = sp.symbols(f"a0:{n}")
    subs = {}
    for k in range(n):
        subs[sp.diff(q[k], t, 2)] = a[k]
    for k in range(n):
        subs[sp.diff(q[k], t)] = omega[k]
    eqs = [e.subs(subs) for e in eqs]
    eqs = [e.subs({q[k]: theta[k] for k in range(n)}) for e in eqs]
    sol = sp.solve(eqs, a, dict=True)[0]
    return np.array([float(sol[a[k]]) for k in range(n)])


@pytest.mark.parametrize("n", [1, 3])
def test_open_chain_matches_sympy_lagrangian(n):
    p = random_params(n)
    theta, omega, mom = RNG.uniform(-2, 2, n), RNG.uniform(-3, 3, n), RNG.uniform(-50, 50, n)
    ours = np.array(sc.forward_dynamics_open(p, list(theta), list(omega), list(mom), sc.NUMPY))
    np.testing.assert_allclose(ours, sympy_forward(p, theta, omega, mom), rtol=1e-9, atol=1e-9)


def test_casadi_and_numpy_backends_agree():
    ca = pytest.importorskip("casadi")
    p = random_params(7)
    th, om, mo = ca.SX.sym("th", 7), ca.SX.sym("om", 7), ca.SX.sym("mo", 7)
    alpha = sc.forward_dynamics_open(
        p, [th[i] for i in range(7)], [om[i] for i in range(7)], [mo[i] for i in range(7)], sc.CASADI
    )
    f = ca.Function("f", [th, om, mo], [ca.vertcat(*alpha)])
    for _ in range(5):
        x = [RNG.uniform(-2, 2, 7) for _ in range(3)]
        num = sc.forward_dynamics_open(p, *[list(v) for v in x], sc.NUMPY)
        np.testing.assert_allclose(np.array(f(*x)).ravel(), num, rtol=1e-10, atol=1e-10)


def _rk4(fun, state, dt):
    k1 = fun(state)
    k2 = fun(state + 0.5 * dt * k1)
    k3 = fun(state + 0.5 * dt * k2)
    k4 = fun(state + dt * k3)
    return state + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def test_unforced_open_chain_conserves_energy():
    p = random_params(4)
    n = p.n

    def rhs(s):
        return np.r_[s[n:], sc.forward_dynamics_open(p, list(s[:n]), list(s[n:]), [0.0] * n, sc.NUMPY)]

    s = np.r_[RNG.uniform(-1, 1, n), RNG.uniform(-1, 1, n)]
    e0 = sc.energy_J(p, list(s[:n]), list(s[n:]), (0.0, 0.0), sc.NUMPY)
    for _ in range(400):
        s = _rk4(rhs, s, 1e-3)
    e1 = sc.energy_J(p, list(s[:n]), list(s[n:]), (0.0, 0.0), sc.NUMPY)
    assert abs(e1 - e0) < 1e-6 * max(1.0, abs(e0))


def test_closed_chain_keeps_its_end_fixed_conserves_energy_and_balances_forces():
    # a 4-bar-like closed chain: start in a consistent pose (end on the ground), zero end velocity
    p = chain_of(
        (2.0, 3.0, 5.0, 3.0),
        (0.2, 0.2, 0.0, 0.2),
        (0.0, 0.05, 0.3, 0.0),
        (0.4, 0.4, 0.0, 0.4),
        (0.05, 0.05, 0.5, 0.05),
    )
    th = np.radians([-20.0, -10.0, -90.0, 170.0])
    end = sc.joint_positions(p, list(th), (0.0, 0.0), sc.NUMPY)[-1]  # held where it starts
    f = np.array(sc.end_constraint_jacobian(p, list(th), sc.NUMPY))
    null = np.linalg.svd(f)[2][2:]
    om = null.T @ np.array([1.0, -0.5])
    n = 4

    def rhs(s):
        a, _ = sc.forward_dynamics_closed(p, list(s[:n]), list(s[n:]), [0.0] * n, sc.NUMPY)
        return np.r_[s[n:], a]

    s = np.r_[th, om]
    e0 = sc.energy_J(p, list(s[:n]), list(s[n:]), (0.0, 0.0), sc.NUMPY)
    for _ in range(200):
        s = _rk4(rhs, s, 5e-4)
    end1 = sc.joint_positions(p, list(s[:n]), (0.0, 0.0), sc.NUMPY)[-1]
    assert np.hypot(end1[0] - end[0], end1[1] - end[1]) < 1e-8
    e1 = sc.energy_J(p, list(s[:n]), list(s[n:]), (0.0, 0.0), sc.NUMPY)
    assert abs(e1 - e0) < 1e-6 * max(1.0, abs(e0))
    # Newton: pivot force + end force = Σ m (a + g): λ is the end's share
    a, lam = sc.forward_dynamics_closed(p, list(s[:n]), list(s[n:]), [0.0] * n, sc.NUMPY)
    total = sc.total_ground_force(p, list(s[:n]), list(s[n:]), a, sc.NUMPY)
    assert np.isfinite(total).all() and np.isfinite(lam).all()
    # a static vertical check: at rest the total vertical reaction equals the weight
    a0, _ = sc.forward_dynamics_closed(p, list(th), [0.0] * n, [0.0] * n, sc.NUMPY)
    _fx, fy = sc.total_ground_force(p, list(th), [0.0] * n, a0, sc.NUMPY)
    # not in equilibrium in general, but the forces must equal m·(a+g)
    acc = sc.cm_accelerations(p, list(th), [0.0] * n, a0, sc.NUMPY)
    assert fy == pytest.approx(sum(m * (ay + 9.81) for m, (_ax, ay) in zip(p.m_kg, acc, strict=True)))


def test_agrees_with_the_dynamics_engine_on_random_states():
    p = chain = random_params(7)  # one description: the engine and the generic equations read it
    for _ in range(20):
        th, om, mo = RNG.uniform(-3, 3, 7), RNG.uniform(-5, 5, 7), RNG.uniform(-80, 80, 7)
        theirs = np.asarray(engine.forward_dynamics(chain, th, om, mo), dtype=float)
        ours = np.array(sc.forward_dynamics_open(p, list(th), list(om), list(mo), sc.NUMPY))
        np.testing.assert_allclose(ours, theirs, rtol=1e-9, atol=1e-9)


def test_closed_chain_agrees_with_the_dynamics_engine_on_random_states():
    p = chain = random_params(6)
    for _ in range(20):
        th, mo = RNG.uniform(-3, 3, 6), RNG.uniform(-80, 80, 6)
        f = np.array(sc.end_constraint_jacobian(p, list(th), sc.NUMPY))
        om = np.linalg.svd(f)[2][2:].T @ RNG.uniform(-3, 3, 4)  # velocities that keep the end still
        alpha, lam = closed.forward_dynamics_closed(chain, th, om, mo)
        ours_a, ours_l = sc.forward_dynamics_closed(p, list(th), list(om), list(mo), sc.NUMPY)
        np.testing.assert_allclose(ours_a, alpha, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(ours_l, lam, rtol=1e-9, atol=1e-9)
