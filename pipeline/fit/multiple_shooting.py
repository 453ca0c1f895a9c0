"""Direct multiple shooting of one fit stage with CasADi + IPOPT (thesis §4.5, made fast).

A *stage* is what the thesis optimised in one go: single support (foot flat → heel rise) or double
support, with one moment spline per joint across the stage. Decision variables: the state
x = (θ, ω) of every sub-phase chain at every shooting node (the data's own frames) and the moment
nodes. Constraints: each interval's RK4 integration (n_sub steps) lands on the next node's state;
a sub-phase starts where the previous ended (a newly freed segment starts from rest at its held
angle); a closed chain starts on its held point with zero end velocity (the acceleration-level
constraint keeps it there). The objective is the least-squares form of Eqs 4.21–4.22: the sum over
channels of the mean squared (prediction − mean)/SD at every node, plus an optional weak prior on
the moment nodes' second differences (README "Known properties": moments are not identifiable
without it). States are initialised from the trial's kinematics, so the strongly unstable chain
never has to be shot across a whole phase.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from pipeline.errors import GaitlabError
from pipeline.fit import moment_basis
from pipeline.fit import symbolic_chain as sc
from pipeline.fit.phase_models import PhaseModel


@dataclass(frozen=True)
class SubPhase:
    model: PhaseModel
    time_s: np.ndarray                 # (N+1,) shooting-node instants
    pivot_m: tuple[float, float]       # p_1 on the floor
    closure_m: tuple[float, float] | None = None   # held far end (closed chains)
    fixed_points_m: dict = field(default_factory=dict)   # contract point -> (x, y) m, not in the chain
    fixed_angles_rad: dict = field(default_factory=dict)  # contract segment -> φ (rad), not in the chain


@dataclass(frozen=True)
class Stage:
    name: str
    subphases: tuple[SubPhase, ...]
    joint_names: tuple[str, ...]       # (n_joints,) moment channels, chain convention
    node_times_s: np.ndarray           # (n_nodes,)
    prior_sd_Nm: float | None = 5.0    # second-difference prior; None = no prior
    n_sub: int = 2                     # RK4 steps per shooting interval


@dataclass(frozen=True)
class StageResult:
    states: tuple[np.ndarray, ...]     # per sub-phase (N+1, 2n): θ then ω (rad, rad/s)
    nodes_Nm: np.ndarray               # (n_nodes, n_joints) chain convention
    objective: float
    iterations: int
    success: bool
    message: str
    wall_s: float


def point_expressions(sub: SubPhase, theta, bk: sc.Backend) -> dict[str, tuple]:
    """Contract joint centres (m) of a sub-phase as functions of θ (fixed points as constants)."""
    m = sub.model
    joints = sc.joint_positions(m.params, theta, sub.pivot_m, bk)
    out = {name: pt for name, pt in zip(m.point_names, joints) if name}
    out["hat_cm"] = sc.cm_positions(m.params, theta, sub.pivot_m, bk)[m.hat_index]
    out.update({k: tuple(v) for k, v in sub.fixed_points_m.items()})
    return out


def angle_expressions(sub: SubPhase, theta) -> dict[str, object]:
    """Contract segment angles (rad) of a sub-phase: φ = θ + offset; held segments constant."""
    out = {name: theta[i] + off for i, (name, off) in
           enumerate(zip(sub.model.segment_names, sub.model.angle_offset_rad))}
    out.update(sub.fixed_angles_rad)
    return out


def channel_values(sub: SubPhase, theta, bk: sc.Backend) -> dict[tuple[str, str, str], object]:
    """Tracked channels: ('joint_centres_mm', name, 'x'|'y') in mm, ('segment_angles_deg', name, '')."""
    vals = {}
    for name, (x, y) in point_expressions(sub, theta, bk).items():
        vals[("joint_centres_mm", name, "x")] = 1000.0 * x
        vals[("joint_centres_mm", name, "y")] = 1000.0 * y
    for name, phi in angle_expressions(sub, theta).items():
        vals[("segment_angles_deg", name, "")] = phi * (180.0 / np.pi)
    return vals


def chain_moments(sub: SubPhase, joint_names: tuple[str, ...], m_vec) -> list:
    """Map stage moments (n_joints,) onto the sub-phase chain's joints (0 at a free pivot)."""
    return [m_vec[joint_names.index(j)] if j else 0.0 for j in sub.model.joint_names]


def _xdot(sub: SubPhase, th, om, chain_m):
    """ẋ = (ω, α) of a sub-phase chain; chain_m are its joint moments in chain order."""
    p = sub.model.params
    if sub.model.closed:
        alpha, _ = sc.forward_dynamics_closed(p, th, om, chain_m, sc.CASADI)
    else:
        alpha = sc.forward_dynamics_open(p, th, om, chain_m, sc.CASADI)
    return ca.vertcat(*om, *alpha)


def rk4_interval_function(sub: SubPhase, joint_names, n_sub: int) -> ca.Function:
    """x_{k+1} = F(x_k, M at the 2·n_sub+1 RK4 instants (n_joints × (2 n_sub + 1)), h)."""
    n, nj = sub.model.n, len(joint_names)
    x, h = ca.SX.sym("x", 2 * n), ca.SX.sym("h")
    m_all = ca.SX.sym("m", nj, 2 * n_sub + 1)
    msym = ca.SX.sym("m", nj)
    chain_m = chain_moments(sub, joint_names, [msym[i] for i in range(nj)])
    xs = ca.SX.sym("xs", 2 * n)
    f = ca.Function("f", [xs, msym], [_xdot(sub, [xs[i] for i in range(n)],
                                             [xs[n + i] for i in range(n)], chain_m)])
    xk = x
    for s in range(n_sub):
        m0, mh, m1 = m_all[:, 2 * s], m_all[:, 2 * s + 1], m_all[:, 2 * s + 2]
        k1 = f(xk, m0)
        k2 = f(xk + 0.5 * h * k1, mh)
        k3 = f(xk + 0.5 * h * k2, mh)
        k4 = f(xk + h * k3, m1)
        xk = xk + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return ca.Function("F", [x, m_all, h], [xk])


def rk4_instants(time_s: np.ndarray, n_sub: int) -> np.ndarray:
    """(N, 2 n_sub + 1) instants at which RK4 evaluates the moments in each interval."""
    t0, t1 = time_s[:-1], time_s[1:]
    frac = np.linspace(0.0, 1.0, 2 * n_sub + 1)
    return t0[:, None] + (t1 - t0)[:, None] * frac[None, :]


def _tracking_terms(stage: Stage, xs_vars, targets: dict) -> dict:
    """Per channel: mean over tracked nodes of ((prediction − mean)/SD)² (Eq. 4.21 squared)."""
    sums: dict = {}
    counts: dict = {}
    offset = 0
    for j, (sub, xv) in enumerate(zip(stage.subphases, xs_vars)):
        n = sub.model.n
        first = 0 if j == 0 else 1   # a sub-phase's first node is the previous one's last
        for k in range(first, len(sub.time_s)):
            th = [xv[i, k] for i in range(n)]
            vals = channel_values(sub, th, sc.CASADI)
            idx = offset + k - first
            for key, (mean, sd) in targets.items():
                if key not in vals or not np.isfinite(mean[idx]) or not sd[idx] > 0:
                    continue
                z = (vals[key] - float(mean[idx])) / float(sd[idx])
                sums[key] = sums.get(key, 0.0) + z * z
                counts[key] = counts.get(key, 0) + 1
        offset += len(sub.time_s) - first
    return {key: sums[key] / counts[key] for key in sums}


def n_tracked(stage: Stage) -> int:
    """Number of distinct tracked instants of a stage (shared sub-phase boundaries count once)."""
    return sum(len(s.time_s) for s in stage.subphases) - (len(stage.subphases) - 1)


def prior_term(nodes, prior_sd_Nm: float) -> object:
    """Mean over joints and interior nodes of (second difference / prior SD)²."""
    n_nodes, n_j = nodes.shape
    total = 0.0
    for j in range(n_j):
        for k in range(1, n_nodes - 1):
            d2 = (nodes[k + 1, j] - 2 * nodes[k, j] + nodes[k - 1, j]) / prior_sd_Nm
            total = total + d2 * d2
    return total / (n_nodes - 2)


def _add_continuity(opti: ca.Opti, stage: Stage, xs_vars, nodes) -> None:
    nb = moment_basis.basis
    for sub, xv in zip(stage.subphases, xs_vars):
        F = rk4_interval_function(sub, stage.joint_names, stage.n_sub)
        inst = rk4_instants(sub.time_s, stage.n_sub)
        for k in range(len(sub.time_s) - 1):
            b = nb(stage.node_times_s, inst[k])            # (2 n_sub + 1, n_nodes)
            m_k = ca.mtimes(nodes.T, ca.DM(b.T))           # (n_joints, 2 n_sub + 1)
            h = (sub.time_s[k + 1] - sub.time_s[k]) / stage.n_sub
            opti.subject_to(F(xv[:, k], m_k, h) == xv[:, k + 1])


def _add_links(opti: ca.Opti, stage: Stage, xs_vars) -> None:
    """Sub-phase j+1 starts in sub-phase j's final state; newly freed links from rest."""
    for j in range(len(stage.subphases) - 1):
        a, b = stage.subphases[j], stage.subphases[j + 1]
        na, nb_ = a.model.n, b.model.n
        for i, name in enumerate(b.model.segment_names):
            if name in a.model.segment_names:
                ia = a.model.segment_names.index(name)
                opti.subject_to(xs_vars[j + 1][i, 0] == xs_vars[j][ia, -1])
                opti.subject_to(xs_vars[j + 1][nb_ + i, 0] == xs_vars[j][na + ia, -1])
            else:
                held = a.fixed_angles_rad[name] - b.model.angle_offset_rad[i]
                opti.subject_to(xs_vars[j + 1][i, 0] == held)
                opti.subject_to(xs_vars[j + 1][nb_ + i, 0] == 0.0)


def _add_closures(opti: ca.Opti, stage: Stage, xs_vars) -> None:
    for sub, xv in zip(stage.subphases, xs_vars):
        if not sub.model.closed:
            continue
        n = sub.model.n
        th = [xv[i, 0] for i in range(n)]
        end = sc.joint_positions(sub.model.params, th, sub.pivot_m, sc.CASADI)[-1]
        opti.subject_to(end[0] == sub.closure_m[0])
        opti.subject_to(end[1] == sub.closure_m[1])
        f = sc.end_constraint_jacobian(sub.model.params, th, sc.CASADI)
        for row in f:
            opti.subject_to(sum(row[i] * xv[n + i, 0] for i in range(n)) == 0)


def solve_stage(stage: Stage, targets: dict, x_init: list[np.ndarray], nodes_init: np.ndarray,
                max_iter: int = 200, extra_constraints=None) -> StageResult:
    """Fit one stage. targets: channel key -> (mean (n_tracked,), sd (n_tracked,)).

    x_init: per sub-phase (N+1, 2n); nodes_init: (n_nodes, n_joints). Deterministic.
    """
    t0 = time.perf_counter()
    opti = ca.Opti()
    xs_vars = [opti.variable(2 * s.model.n, len(s.time_s)) for s in stage.subphases]
    nodes = opti.variable(len(stage.node_times_s), len(stage.joint_names))
    _add_continuity(opti, stage, xs_vars, nodes)
    _add_links(opti, stage, xs_vars)
    _add_closures(opti, stage, xs_vars)
    if extra_constraints is not None:
        extra_constraints(opti, xs_vars, nodes)
    terms = _tracking_terms(stage, xs_vars, targets)
    if not terms:
        raise GaitlabError(f"stage {stage.name}: no experimental channel to fit (all targets missing)")
    objective = sum(terms.values())
    if stage.prior_sd_Nm:
        objective = objective + prior_term(nodes, stage.prior_sd_Nm)
    opti.minimize(objective)
    for xv, x0 in zip(xs_vars, x_init):
        opti.set_initial(xv, np.asarray(x0, float).T)
    opti.set_initial(nodes, np.asarray(nodes_init, float))
    opti.solver("ipopt", {"print_time": False, "expand": True},
                {"print_level": 0, "max_iter": max_iter, "tol": 1e-10, "acceptable_tol": 1e-7,
                 "sb": "yes", "mu_strategy": "adaptive"})
    try:
        sol = opti.solve()
        ok, msg = True, "solved"
    except RuntimeError as error:
        sol, ok, msg = opti.debug, False, f"IPOPT stopped: {error}".splitlines()[0]
    stats = opti.stats()
    states = tuple(np.asarray(sol.value(xv), float).reshape(2 * s.model.n, -1).T
                   for xv, s in zip(xs_vars, stage.subphases))
    node_vals = np.asarray(sol.value(nodes), float).reshape(len(stage.node_times_s), -1)
    obj = float(sol.value(objective))
    if not np.isfinite(obj) or not all(np.isfinite(s).all() for s in states):
        raise GaitlabError(f"the {stage.name} fit diverged (non-finite states); check the trial's "
                           "joint centres and anthropometrics")
    return StageResult(states, node_vals, obj, int(stats.get("iter_count", -1)), ok,
                       stats.get("return_status", msg) if ok else msg, time.perf_counter() - t0)
