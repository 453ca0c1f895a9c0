"""Re-simulate a fitted stage from its returned solution (initial state + moment nodes).

This is the forward simulation the fit's `predicted` block comes from: the same chain equations
(`symbolic_chain`, NumPy backend) and the same fixed-step RK4 grid as the optimiser, shot once from
the stage's initial state through every sub-phase. It is deterministic, so re-running it on a
stored `solution` reproduces `predicted` bit for bit.
"""

from __future__ import annotations

import numpy as np

from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.fit import moment_basis
from gaitlab.pipeline.fit import symbolic_chain as sc
from gaitlab.pipeline.fit.multiple_shooting import Stage, SubPhase, chain_moments, rk4_instants


def _alpha(sub: SubPhase, x: np.ndarray, chain_m: list) -> tuple[list, list]:
    n = sub.model.n
    th, om = [float(v) for v in x[:n]], [float(v) for v in x[n:]]
    if sub.model.closed:
        return sc.forward_dynamics_closed(sub.model.params, th, om, chain_m, sc.NUMPY)
    return sc.forward_dynamics_open(sub.model.params, th, om, chain_m, sc.NUMPY), [0.0, 0.0]


def _xdot(sub, x, m_vec, joint_names):
    n = sub.model.n
    alpha, _ = _alpha(sub, x, chain_moments(sub, joint_names, list(m_vec)))
    return np.concatenate([x[n:], alpha])


def integrate_subphase(stage: Stage, sub: SubPhase, x0: np.ndarray, nodes_Nm: np.ndarray) -> np.ndarray:
    """(N+1, 2n) states at the sub-phase's nodes, RK4 with stage.n_sub steps per interval."""
    inst = rk4_instants(sub.time_s, stage.n_sub)
    out = [np.asarray(x0, float)]
    for k in range(len(sub.time_s) - 1):
        m = moment_basis.basis(stage.node_times_s, inst[k]) @ nodes_Nm  # (2 n_sub + 1, n_joints)
        h = (sub.time_s[k + 1] - sub.time_s[k]) / stage.n_sub
        x = out[-1]
        for s in range(stage.n_sub):
            m0, mh, m1 = m[2 * s], m[2 * s + 1], m[2 * s + 2]
            k1 = _xdot(sub, x, m0, stage.joint_names)
            k2 = _xdot(sub, x + 0.5 * h * k1, mh, stage.joint_names)
            k3 = _xdot(sub, x + 0.5 * h * k2, mh, stage.joint_names)
            k4 = _xdot(sub, x + h * k3, m1, stage.joint_names)
            x = x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        if not np.isfinite(x).all() or np.abs(x[: sub.model.n]).max() > 50.0:
            raise GaitlabError(
                f"the {sub.model.name} simulation diverged at t = {sub.time_s[k + 1]:.3f} s; "
                "the fitted solution is not physically usable"
            )
        out.append(x)
    return np.array(out)


def next_initial_state(a: SubPhase, b: SubPhase, xa_end: np.ndarray) -> np.ndarray:
    """Sub-phase b's initial state from a's final one (freed links start at rest at their held angle)."""
    na, nb = a.model.n, b.model.n
    x = np.zeros(2 * nb)
    for i, name in enumerate(b.model.segment_names):
        if name in a.model.segment_names:
            ia = a.model.segment_names.index(name)
            x[i], x[nb + i] = xa_end[ia], xa_end[na + ia]
        else:
            x[i] = a.fixed_angles_rad[name] - b.model.angle_offset_rad[i]
    return x


def simulate_stage(stage: Stage, x0: np.ndarray, nodes_Nm: np.ndarray) -> tuple[np.ndarray, ...]:
    """Per sub-phase (N+1, 2n) states, shot from x0 through the whole stage."""
    states, x = [], np.asarray(x0, float)
    for j, sub in enumerate(stage.subphases):
        if j > 0:
            x = next_initial_state(stage.subphases[j - 1], sub, states[-1][-1])
        states.append(integrate_subphase(stage, sub, x, np.asarray(nodes_Nm, float)))
    return tuple(states)
