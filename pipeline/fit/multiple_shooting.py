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
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from gaitlab.pipeline.dynamics import symbolic_chain as sc
from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.fit import lifted, moment_basis
from gaitlab.pipeline.fit.phase_models import PhaseModel

MAX_CPU_S = 120.0  # IPOPT stops (and says so) rather than hang on a pathological trial


@dataclass(frozen=True)
class SubPhase:
    model: PhaseModel
    time_s: np.ndarray  # (N+1,) shooting-node instants
    pivot_m: tuple[float, float]  # p_1 on the floor
    closure_m: tuple[float, float] | None = None  # held far end (closed chains)
    fixed_points_m: dict = field(default_factory=dict)  # contract point -> (x, y) m, not in the chain
    fixed_angles_rad: dict = field(default_factory=dict)  # contract segment -> φ (rad), not in the chain

    @property
    def held_end_m(self) -> tuple[float, float]:
        """`closure_m` of a closed chain (a sub-phase built closed without one is a bug)."""
        if self.closure_m is None:
            raise ValueError(f"sub-phase {self.model.name!r} has no held far end (closure_m)")
        return self.closure_m


@dataclass(frozen=True)
class Stage:
    name: str
    subphases: tuple[SubPhase, ...]
    joint_names: tuple[str, ...]  # (n_joints,) moment channels, chain convention
    node_times_s: np.ndarray  # (n_nodes,)
    prior_sd_Nm: float | None = 5.0  # second-difference prior; None = no prior
    n_sub: int = 2  # RK4 steps per shooting interval
    magnitude_sd_Nm: float | None = None  # ridge on node values (closed chains: moments that only
    # load the loop are otherwise free)
    body_weight_N: float | None = None  # needed to track GRF in % body weight
    reference_nodes_Nm: np.ndarray | None = None  # (n_nodes, n_joints) centre of the magnitude ridge
    # (None: 0); the normal-data ladder pulls to Winter's
    prior_about_reference: bool = False  # the second-difference prior on nodes − reference_nodes_Nm

    @property
    def weight_N(self) -> float:
        """`body_weight_N` (a stage that tracks GRF built without it is a bug)."""
        if self.body_weight_N is None:
            raise ValueError(f"stage {self.name!r} has no body weight (needed for GRF in %BW)")
        return self.body_weight_N


@dataclass(frozen=True)
class StageResult:
    states: tuple[np.ndarray, ...]  # per sub-phase (N+1, 2n): θ then ω (rad, rad/s)
    nodes_Nm: np.ndarray  # (n_nodes, n_joints) chain convention
    objective: float
    iterations: int
    success: bool
    message: str
    wall_s: float
    terms: dict = field(default_factory=dict)  # channel key -> mean squared normalised error


def point_expressions(sub: SubPhase, theta, bk: sc.Backend) -> dict[str, tuple]:
    """Contract joint centres (m) of a sub-phase as functions of θ (fixed points as constants)."""
    m = sub.model
    joints = sc.joint_positions(m.chain, theta, sub.pivot_m, bk)
    out = {name: pt for name, pt in zip(m.point_names, joints, strict=True) if name}
    out["hat_cm"] = sc.cm_positions(m.chain, theta, sub.pivot_m, bk)[m.hat_index]
    for name, link, along, normal in m.attached_points:
        x, y = joints[link]
        ux, uy = -bk.sin(theta[link]), bk.cos(theta[link])
        out[name] = (x + along * ux - normal * uy, y + along * uy + normal * ux)
    out.update({k: tuple(v) for k, v in sub.fixed_points_m.items()})
    return out


def angle_expressions(sub: SubPhase, theta) -> dict[str, Any]:
    """Contract segment angles (rad) of a sub-phase: φ = θ + offset; held segments constant."""
    out = {
        name: theta[i] + off
        for i, (name, off) in enumerate(zip(sub.model.segment_names, sub.model.angle_offset_rad, strict=True))
    }
    out.update(sub.fixed_angles_rad)
    return out


def channel_values(sub: SubPhase, theta, bk: sc.Backend) -> dict[tuple[str, str, str], Any]:
    """Tracked channels: ('joint_centres_mm', name, 'x'|'y') in mm, ('segment_angles_deg', name, '')."""
    vals = {}
    for name, (x, y) in point_expressions(sub, theta, bk).items():
        vals[("joint_centres_mm", name, "x")] = 1000.0 * x
        vals[("joint_centres_mm", name, "y")] = 1000.0 * y
    for name, phi in angle_expressions(sub, theta).items():
        vals[("segment_angles_deg", name, "")] = phi * (180.0 / np.pi)
    return vals


def chain_moments(sub: SubPhase, joint_names: tuple[str, ...], m_vec) -> list:
    """Map stage moments (n_joints,) onto the sub-phase chain's joints (0 at a free pivot and at a
    joint the stage does not actuate)."""
    return [m_vec[joint_names.index(j)] if j in joint_names else 0.0 for j in sub.model.joint_names]


def _linear_system(sub: SubPhase, th, om, chain_m):
    """(A, rhs) of the chain's acceleration equations (Eq. 3.13 / 5.4), CasADi SX."""
    return lifted.linear_system(sub.model.chain, sub.model.closed, th, om, chain_m)


def dynamics_function(sub: SubPhase, joint_names) -> ca.Function:
    """ẋ = f(x, M) (MX, with the linear solve as one node so derivatives stay cheap)."""
    n, nj = sub.model.n, len(joint_names)
    xs, ms_ = ca.SX.sym("x", 2 * n), ca.SX.sym("m", nj)
    chain_m = chain_moments(sub, joint_names, [ms_[i] for i in range(nj)])
    a, rhs = _linear_system(sub, [xs[i] for i in range(n)], [xs[n + i] for i in range(n)], chain_m)
    system = ca.Function("system", [xs, ms_], [a, rhs])
    x, m = ca.MX.sym("x", 2 * n), ca.MX.sym("m", nj)
    a_mx, rhs_mx = system(x, m)
    sol = ca.solve(a_mx, rhs_mx, "qr")
    return ca.Function("f", [x, m], [ca.vertcat(x[n:], sol[:n])])


def grf_function(sub: SubPhase, joint_names, body_weight_N: float) -> ca.Function:
    """(x, M) -> (lead x, lead y, trail x, trail y) GRF in % body weight (thesis §4.3.4, §5.2.4):
    total = Σ m_i (a_i + g) + resting mass · g; trail = λ (closed chain), lead = total − trail."""
    n, nj = sub.model.n, len(joint_names)
    xs, ms_ = ca.SX.sym("x", 2 * n), ca.SX.sym("m", nj)
    chain_m = chain_moments(sub, joint_names, [ms_[i] for i in range(nj)])
    th, om = [xs[i] for i in range(n)], [xs[n + i] for i in range(n)]
    a, rhs = _linear_system(sub, th, om, chain_m)
    system = ca.Function("system", [xs, ms_], [a, rhs])
    sol_sym = ca.SX.sym("sol", a.shape[0])
    alpha = [sol_sym[i] for i in range(n)]
    fx, fy = sc.total_ground_force(sub.model.chain, th, om, alpha, sc.CASADI, sub.model.static_mass_kg)
    lam = (sol_sym[n], sol_sym[n + 1]) if sub.model.closed else (0.0, 0.0)
    scale = 100.0 / body_weight_N
    force = ca.Function(
        "force",
        [xs, sol_sym],
        [ca.vertcat((fx - lam[0]) * scale, (fy - lam[1]) * scale, lam[0] * scale, lam[1] * scale)],
    )
    x, m = ca.MX.sym("x", 2 * n), ca.MX.sym("m", nj)
    a_mx, rhs_mx = system(x, m)
    return ca.Function("grf", [x, m], [force(x, ca.solve(a_mx, rhs_mx, "qr"))])


GRF_ROWS = {
    ("grf_percent_bw", "lead", "x"): 0,
    ("grf_percent_bw", "lead", "y"): 1,
    ("grf_percent_bw", "trail", "x"): 2,
    ("grf_percent_bw", "trail", "y"): 3,
}


def rk4_interval_function(sub: SubPhase, joint_names, n_sub: int) -> ca.Function:
    """x_{k+1} = F(x_k, M at the 2·n_sub+1 RK4 instants (n_joints × (2 n_sub + 1)), h)."""
    n, nj = sub.model.n, len(joint_names)
    x, h = ca.MX.sym("x", 2 * n), ca.MX.sym("h")
    m_all = ca.MX.sym("m", nj, 2 * n_sub + 1)
    f = dynamics_function(sub, joint_names)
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


def channel_function(sub: SubPhase, keys: list) -> ca.Function:
    """SX function θ (n,) -> tracked channel values (len(keys),) of a sub-phase."""
    th = ca.SX.sym("th", sub.model.n)
    vals = channel_values(sub, [th[i] for i in range(sub.model.n)], sc.CASADI)
    return ca.Function("chan", [th], [ca.vertcat(*[vals[k] for k in keys])])


def _target_rows(keys, targets, offset, nk):
    mean, weight, counts = np.zeros((len(keys), nk)), np.zeros((len(keys), nk)), []
    for r, key in enumerate(keys):
        mu, sd = targets[key]
        mu, sd = np.asarray(mu[offset : offset + nk], float), np.asarray(sd[offset : offset + nk], float)
        ok = np.isfinite(mu) & np.isfinite(sd) & (sd > 0)
        mean[r, ok], weight[r, ok] = mu[ok], 1.0 / sd[ok]
        counts.append(int(ok.sum()))
    return mean, weight, counts


def _sub_predictions(stage: Stage, sub: SubPhase, xv, av, first: int, kin_keys, grf_keys):
    """(len(kin_keys) + len(grf_keys), nk) predicted channels of one sub-phase at its tracked nodes
    (av: its node accelerations, `lifted`)."""
    nk = len(sub.time_s) - first
    rows = []
    if kin_keys:
        rows.append(channel_function(sub, kin_keys).map(nk)(xv[: sub.model.n, first:]))
    if grf_keys:
        grf = node_grf(stage, sub, xv, av, slice(first, None))
        rows.append(grf[[GRF_ROWS[k] for k in grf_keys], :])
    return ca.vertcat(*rows)


def node_grf(stage: Stage, sub: SubPhase, xv, av, cols: slice | list) -> ca.MX:
    """(4, k) GRF (%BW, rows GRF_ROWS) of a sub-phase at its shooting nodes `cols`, from the node
    states xv and node accelerations av (`lifted`: the chain's [α; λ] there)."""
    if not stage.body_weight_N:
        raise GaitlabError("tracking GRF needs the body weight; give the subject's mass")
    m = sub.model
    c = np.r_[lifted.param_vector(m.chain), m.static_mass_kg, 100.0 / stage.body_weight_N]
    k = len(range(len(sub.time_s))[cols]) if isinstance(cols, slice) else len(cols)
    f = lifted.ground_force(m.n, m.closed, m.chain.gravity_m_s2)
    return f.map(k)(xv[:, cols], av[:, cols], ca.DM(c))


def _tracking_residuals(stage: Stage, xs_vars, node_accels, targets: dict) -> dict:
    """Per channel key: residual vector r with Σ r² = mean over tracked nodes of
    ((prediction − mean)/SD)² (the square of Eq. 4.21's RMS)."""
    keys = sorted(targets)
    parts: dict = {k: [] for k in keys}
    counts, offset = dict.fromkeys(keys, 0), 0
    for j, (sub, xv, av) in enumerate(zip(stage.subphases, xs_vars, node_accels, strict=True)):
        first = 0 if j == 0 else 1  # a sub-phase's first node is the previous one's last
        nk = len(sub.time_s) - first
        avail = _available(sub)
        kin_keys = [k for k in keys if k in avail]
        grf_keys = [k for k in keys if k in GRF_ROWS]
        sub_keys = kin_keys + grf_keys
        mean, weight, cnt = _target_rows(sub_keys, targets, offset, nk)
        for key, c in zip(sub_keys, cnt, strict=True):
            counts[key] += c
        pred = _sub_predictions(stage, sub, xv, av, first, kin_keys, grf_keys)
        z = (pred - ca.DM(mean)) * ca.DM(weight)
        for r, key in enumerate(sub_keys):
            parts[key].append(z[r, :].T)
        offset += nk
    return {k: ca.vertcat(*parts[k]) / np.sqrt(counts[k]) for k in keys if counts[k] > 0}


def _available(sub: SubPhase) -> set:
    return set(channel_values(sub, [0.0] * sub.model.n, sc.NUMPY))


def n_tracked(stage: Stage) -> int:
    """Number of distinct tracked instants of a stage (shared sub-phase boundaries count once)."""
    return sum(len(s.time_s) for s in stage.subphases) - (len(stage.subphases) - 1)


def prior_residuals(nodes, prior_sd_Nm: float):
    """Residuals whose Σ r² is the mean over interior nodes of Σ_joints (second difference / SD)²."""
    n_nodes = nodes.shape[0]
    d2 = (nodes[2:, :] - 2 * nodes[1:-1, :] + nodes[:-2, :]) / prior_sd_Nm
    return ca.vec(d2) / np.sqrt(n_nodes - 2)


def moment_selection(sub: SubPhase, joint_names: tuple[str, ...]) -> np.ndarray:
    """(chain moments, stage joints) 0/1 matrix: the chain's joint moments from the stage's
    (`chain_moments` as a matrix)."""
    names = sub.model.joint_names
    sel = np.zeros((len(names), len(joint_names)))
    for k, name in enumerate(names):
        if name in joint_names:
            sel[k, joint_names.index(name)] = 1.0
    return sel


def moment_instants(stage: Stage, sub: SubPhase) -> np.ndarray:
    """(N·2s + 1,) the instants where RK4 needs the moments (s steps per interval): interval k's
    fractions j/(2s), j = 0 … 2s − 1, at column k·2s + j, then the last node."""
    t0, dt, ns = sub.time_s[:-1], np.diff(sub.time_s), stage.n_sub
    frac = np.arange(2 * ns) / (2 * ns)
    return np.r_[(t0[:, None] + dt[:, None] * frac[None, :]).ravel(), sub.time_s[-1]]


def curvature_scale(stage: Stage) -> float:
    """κ = c · h̄²/6 (N·m) is the NLP's variable for a node's second derivative c (h̄ the mean node
    spacing): the size of the spline's curvature term, so that it is scaled like the node values."""
    return float(np.mean(np.diff(stage.node_times_s))) ** 2 / 6.0


def spline_moments(stage: Stage, nodes, kappa, times_s: np.ndarray):
    """(n_joints, len(times_s)) the stage's moment splines at `times_s` from the node values and
    the nodes' scaled second derivatives κ (`moment_basis.local_basis`: local in the variables)."""
    ly, lc = moment_basis.local_basis(stage.node_times_s, times_s)
    lc = lc / curvature_scale(stage)
    return ca.mtimes(nodes.T, ca.sparsify(ca.DM(ly.T))) + ca.mtimes(kappa.T, ca.sparsify(ca.DM(lc.T)))


def spline_conditions(stage: Stage, nodes, kappa):
    """The not-a-knot spline's conditions tying κ to the node values (= 0), rows scaled to 1."""
    ty, tc = moment_basis.continuity_rows(stage.node_times_s)
    tc = tc / curvature_scale(stage)
    scale = 1.0 / np.max(np.abs(np.c_[ty, tc]), axis=1, keepdims=True)
    return ca.vec(
        ca.mtimes(ca.sparsify(ca.DM(ty * scale)), nodes) + ca.mtimes(ca.sparsify(ca.DM(tc * scale)), kappa)
    )


def initial_curvature(stage: Stage, nodes: np.ndarray) -> np.ndarray:
    """κ of the spline through `nodes` (n_nodes, n_joints)."""
    return moment_basis.second_derivatives(stage.node_times_s, nodes) * curvature_scale(stage)


def _moment_columns(stage: Stage, sub: SubPhase, nodes, curv) -> tuple[list, Any]:
    """([step][instant 0, ½, 1] chain moments (n_m, N) at the RK4 instants, chain moments at the
    nodes (n_m, N + 1))."""
    n_int, two_s = len(sub.time_s) - 1, 2 * stage.n_sub
    sel = ca.sparsify(ca.DM(moment_selection(sub, stage.joint_names)))
    chain = ca.mtimes(sel, spline_moments(stage, nodes, curv, moment_instants(stage, sub)))
    steps = [
        [chain[:, [k * two_s + 2 * s + j for k in range(n_int)]] for j in range(3)]
        for s in range(stage.n_sub)
    ]
    return steps, chain[:, [k * two_s for k in range(n_int + 1)]]


def _dims(sub: SubPhase):
    m = sub.model
    return m.n, m.closed, len(m.joint_names), m.chain.gravity_m_s2


def lifted_sizes(stage: Stage, sub: SubPhase) -> tuple[tuple[int, int], ...]:
    """Shapes of a sub-phase's lifted variables (`lifted`): node and stage accelerations."""
    n_a, n_int = lifted.n_accel(sub.model.n, sub.model.closed), len(sub.time_s) - 1
    return (n_a, n_int + 1), (n_a, n_int * (4 * stage.n_sub - 1))


def _shooting(stage: Stage, sub: SubPhase, xv, lift: tuple, nodes, curv) -> list:
    """Shooting gaps (lifted RK4 of each interval minus the next node's state; linear in the
    variables) and the equations of motion A·a − rhs at every node and RK4 stage (all 0)."""
    node_a, stage_a = lift
    n, closed, n_m, g = _dims(sub)
    n_int, p = len(sub.time_s) - 1, ca.DM(lifted.param_vector(sub.model.chain))
    r = lifted.residual(n, closed, n_m, g)
    steps, at_nodes = _moment_columns(stage, sub, nodes, curv)
    out = [ca.vec(r.map(n_int + 1)(xv, node_a, at_nodes, p))]

    def accel(s, q, state, m):
        if (s, q) == (0, 0):
            return node_a[:, :-1]
        blk = lifted.stage_block(s, q)
        a = stage_a[:, blk * n_int : (blk + 1) * n_int]
        out.append(ca.vec(r.map(n_int)(state, a, m, p)))
        return a

    ends = lifted.rk4_sweep(n, stage.n_sub, xv[:, :-1], np.diff(sub.time_s) / stage.n_sub, steps, accel)
    return [ca.vec(ends - xv[:, 1:]), *out]


def initial_lift(stage: Stage, sub: SubPhase, x_init: np.ndarray, nodes_init: np.ndarray) -> list[np.ndarray]:
    """Start values of the lifted variables (`lifted_sizes`): the accelerations of the RK4 run from
    each start-guess node (so the start guess satisfies every equation of motion exactly)."""
    n, closed, n_m, g = _dims(sub)
    n_int, p = len(sub.time_s) - 1, ca.DM(lifted.param_vector(sub.model.chain))
    acc = lifted.accelerations(n, closed, n_m, g)
    nodes = np.asarray(nodes_init, float)
    curv = ca.DM(initial_curvature(stage, nodes))
    steps, at_nodes = _moment_columns(stage, sub, ca.DM(nodes), curv)
    xv = ca.DM(np.asarray(x_init, float).T)
    node_a = acc.map(n_int + 1)(xv, at_nodes, p)
    blocks: dict = {}

    def accel(s, q, state, m):
        if (s, q) == (0, 0):
            return node_a[:, :-1]
        blocks[lifted.stage_block(s, q)] = a = acc.map(n_int)(state, m, p)
        return a

    lifted.rk4_sweep(n, stage.n_sub, xv[:, :-1], np.diff(sub.time_s) / stage.n_sub, steps, accel)
    stage_a = ca.horzcat(*[blocks[b] for b in range(4 * stage.n_sub - 1)])
    return [np.asarray(v, float) for v in (node_a, stage_a)]


def _links(stage: Stage, xs_vars) -> list:
    """Sub-phase j+1 starts in sub-phase j's final state; newly freed links from rest."""
    g = []
    for j in range(len(stage.subphases) - 1):
        a, b = stage.subphases[j], stage.subphases[j + 1]
        na, nb = a.model.n, b.model.n
        for i, name in enumerate(b.model.segment_names):
            if name in a.model.segment_names:
                ia = a.model.segment_names.index(name)
                g += [
                    xs_vars[j + 1][i, 0] - xs_vars[j][ia, -1],
                    xs_vars[j + 1][nb + i, 0] - xs_vars[j][na + ia, -1],
                ]
            else:
                held = a.fixed_angles_rad[name] - b.model.angle_offset_rad[i]
                g += [xs_vars[j + 1][i, 0] - held, xs_vars[j + 1][nb + i, 0]]
        for i, name in enumerate(a.model.segment_names):  # a link coming to rest (foot flat)
            if name not in b.model.segment_names and name in b.fixed_angles_rad:
                g += [
                    xs_vars[j][i, -1] + a.model.angle_offset_rad[i] - b.fixed_angles_rad[name],
                    xs_vars[j][na + i, -1],
                ]
    return g


def _closures(stage: Stage, xs_vars) -> list:
    """A closed chain starts with its far end on the held point and at rest there."""
    g = []
    for j, (sub, xv) in enumerate(zip(stage.subphases, xs_vars, strict=True)):
        if not sub.model.closed or (j > 0 and stage.subphases[j - 1].model.closed):
            continue  # a closed chain continuing a closed one is closed already (no redundant rows)
        n = sub.model.n
        th = [xv[i, 0] for i in range(n)]
        end = sc.joint_positions(sub.model.chain, th, sub.pivot_m, sc.CASADI)[-1]
        g += [end[0] - sub.held_end_m[0], end[1] - sub.held_end_m[1]]
        for row in sc.end_constraint_jacobian(sub.model.chain, th, sc.CASADI):
            g.append(sum(row[i] * xv[n + i, 0] for i in range(n)))
    return g


# IPOPT stops early ("acceptable") once, for 3 iterations in a row, the objective changes by less than
# 1e-6 relative with the constraints held to 1e-2 and the NLP error ≤ 1e-2, or when the objective has
# settled (`SETTLED_*`); `feasible` then moves the solution onto the constraints exactly (≤ 1e-10),
# so the states are the RK4 integration of the fitted moments and the objective a feasible point's.
# Gauss–Newton converges only linearly on a non-zero-residual fit (the constraints' curvature times
# their multipliers is missing from its Hessian): PiG's DS stage had its objective to 6 digits by
# iteration 20, then spent 70 more on a direction the objective barely sees, its constraint violation
# falling by a constant 0.81 per iteration to the former stop at 1e-8. Measured 18 Dec 2026 with
# `python tools/fit_stopping.py` (PiG and the 12 cohort-dev subjects, 26 stages, against the former
# strict stop): 11–132 iterations instead of 14–300, objectives within 1.5e-4 relative (median 1e-6),
# moment nodes within 0.18 N·m (median 0.02); a stage that never met the strict stop (HC039A's DS)
# now converges.
ACCEPTABLE = {
    "acceptable_tol": 1e-2,
    "acceptable_constr_viol_tol": 1e-2,
    "acceptable_obj_change_tol": 1e-6,
    "acceptable_iter": 3,
}
# IPOPT is also stopped when its objective has settled: the last `SETTLED_ITERATIONS` iterates' objectives
# within `SETTLED_REL` of each other (relative) and the constraints within `SETTLED_VIOLATION` (then
# `feasible` meets them). Gauss–Newton without the constraints' curvature can cycle near the optimum
# instead of converging: HC032A's toe-rocker DS stage (cohort-dev) had its objective at 6.1422 by
# iteration 9, then went round a 4-iterate cycle (constraint violation 0.01 → 0.07, half steps) for
# 210 iterations until IPOPT's own acceptable test happened to pass.
SETTLED_ITERATIONS = 8
SETTLED_REL = 1e-4
SETTLED_VIOLATION = 0.1
FEASIBLE_TOL = 1e-10  # `feasible`: largest constraint violation left (rad, rad/s, m, N·m)
FEASIBLE_STEPS = 10
# MUMPS's pivot tolerance: with the lifted accelerations (`lifted`) the default 1e-6 let MUMPS pick
# pivots small enough to misreport the KKT matrix's inertia, and IPOPT then regularised steps that
# needed none (the noise-free recovery stalled at 0.004 after 400 iterations; with 1e-4: 4).
LINEAR_SOLVER = {"mumps_pivtol": 1e-4}
# No second-order corrections of rejected steps: with the Gauss–Newton Hessian (no constraint
# curvature) they made IPOPT cycle near the optimum, alternating corrected full steps and halved
# ones with the objective changing in the 7th digit. Measured 18 Dec 2026 on the dev cohort
# (`gaitlab study`, 12 subjects): 3 of 4 toe-rocker DS stages that stopped at max_iter (300, then
# the MET-held fallback) now converge (168–295 iterations; lower cost for each), HC002D's DS in 30
# instead of 126 iterations and HC039A's in 40 instead of 153 (same figures); the real trials'
# (tools/continuous_figures.py, Sum and Continuous) figures are unchanged. The Continuous fit keeps
# IPOPT's corrections (`solve_stage(..., second_order_corrections=True)`): without them PiG's took 60
# iterations instead of 51 (`gaitlab bench fit`: 3.25 s vs 2.63 s), the same optimum.
NO_SECOND_ORDER_CORRECTIONS = {"max_soc": 0}


class _Settled(ca.Callback):
    """IPOPT's iteration callback: asks IPOPT to stop once the objective has settled (`SETTLED_*`)."""

    def __init__(self, n_x: int, lbg: list, ubg: list) -> None:
        ca.Callback.__init__(self)
        self.n_x, self.lb, self.ub = n_x, np.asarray(lbg, float), np.asarray(ubg, float)
        self.objectives: list[float] = []
        self.settled = False
        self.construct("settled", {})

    def get_n_in(self) -> int:
        return int(ca.nlpsol_n_out())

    def get_n_out(self) -> int:
        return 1

    def get_name_in(self, i: int) -> str:
        return str(ca.nlpsol_out(i))

    def get_name_out(self, i: int) -> str:
        return "stop"

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        sizes = {"f": 1, "x": self.n_x, "lam_x": self.n_x, "g": self.lb.size, "lam_g": self.lb.size}
        name = ca.nlpsol_out(i)
        return ca.Sparsity.dense(sizes[name]) if name in sizes else ca.Sparsity(0, 0)

    def eval(self, arg: Sequence[ca.DM]) -> list[int]:
        self.objectives.append(float(arg[ca.nlpsol_out().index("f")]))
        g = np.asarray(arg[ca.nlpsol_out().index("g")], float).ravel()
        last = np.asarray(self.objectives[-SETTLED_ITERATIONS:])
        self.settled = (
            last.size == SETTLED_ITERATIONS
            and float(np.ptp(last)) <= SETTLED_REL * abs(float(last[-1]))
            and float(np.abs(g - np.clip(g, self.lb, self.ub)).max(initial=0.0)) <= SETTLED_VIOLATION
        )
        return [1 if self.settled else 0]


def _residual(stage: Stage, terms: dict, nodes):
    """The least-squares residual vector: tracking terms, then the moment priors."""
    residual = ca.vertcat(*terms.values())
    centre = 0.0 if stage.reference_nodes_Nm is None else ca.DM(np.asarray(stage.reference_nodes_Nm, float))
    if stage.prior_sd_Nm:
        smoothed = nodes - centre if stage.prior_about_reference else nodes
        residual = ca.vertcat(residual, prior_residuals(smoothed, stage.prior_sd_Nm))
    if stage.magnitude_sd_Nm:
        residual = ca.vertcat(
            residual, ca.vec(nodes - centre) / (stage.magnitude_sd_Nm * np.sqrt(nodes.numel()))
        )
    return residual


def _start(stage: Stage, x_init: list[np.ndarray], nodes_init: np.ndarray) -> np.ndarray:
    """The start vector in the NLP's layout: states, nodes, their second derivatives, then each
    sub-phase's accelerations."""
    nodes = np.asarray(nodes_init, float)
    parts = [np.asarray(x, float).T.ravel(order="F") for x in x_init] + [
        nodes.ravel(order="F"),
        initial_curvature(stage, nodes).ravel(order="F"),
    ]
    for sub, x in zip(stage.subphases, x_init, strict=True):
        parts += [a.ravel(order="F") for a in initial_lift(stage, sub, x, nodes_init)]
    return np.concatenate(parts)


def solve_stage(
    stage: Stage,
    targets: dict,
    x_init: list[np.ndarray],
    nodes_init: np.ndarray,
    max_iter: int = 100,
    extra=None,
    second_order_corrections: bool = False,
) -> StageResult:
    """Fit one stage. targets: channel key -> (mean (n_tracked,), sd (n_tracked,)).

    x_init: per sub-phase (N+1, 2n); nodes_init: (n_nodes, n_joints). Deterministic.
    extra(stage, xs_vars, nodes, node_accels) -> (g list, lbg list, ubg list): more constraints
    (Continuous model); node_accels: per sub-phase the chain's [α; λ] at its nodes (`lifted`).
    second_order_corrections: IPOPT's (off by default, `NO_SECOND_ORDER_CORRECTIONS`).
    """
    t0 = time.perf_counter()
    xs_vars = [ca.MX.sym(f"x{j}", 2 * s.model.n, len(s.time_s)) for j, s in enumerate(stage.subphases)]
    nodes = ca.MX.sym("nodes", len(stage.node_times_s), len(stage.joint_names))
    curv = ca.MX.sym("curv", *nodes.shape)
    lifts = [
        tuple(ca.MX.sym(f"{k}{j}", *shape) for k, shape in zip("ab", lifted_sizes(stage, sub), strict=True))
        for j, sub in enumerate(stage.subphases)
    ]
    w = ca.vertcat(
        *[ca.vec(x) for x in xs_vars],
        ca.vec(nodes),
        ca.vec(curv),
        *[ca.vec(v) for lift in lifts for v in lift],
    )
    eq = [
        g
        for sub, xv, lift in zip(stage.subphases, xs_vars, lifts, strict=True)
        for g in _shooting(stage, sub, xv, lift, nodes, curv)
    ]
    g = ca.vertcat(
        spline_conditions(stage, nodes, curv), *eq, *_links(stage, xs_vars), *_closures(stage, xs_vars)
    )
    lbg, ubg = [0.0] * g.shape[0], [0.0] * g.shape[0]
    node_accels = [lift[0] for lift in lifts]
    if extra is not None:
        g_x, lb_x, ub_x = extra(stage, xs_vars, nodes, node_accels)
        g = ca.vertcat(g, *g_x)
        lbg, ubg = lbg + list(lb_x), ubg + list(ub_x)
    terms = _tracking_residuals(stage, xs_vars, node_accels, targets)
    if not terms:
        raise GaitlabError(f"stage {stage.name}: no experimental channel to fit (all targets missing)")
    residual = _residual(stage, terms, nodes)
    settled = _Settled(w.shape[0], lbg, ubg)
    solver = ca.nlpsol(
        "fit",
        "ipopt",
        {"x": w, "f": ca.sumsqr(residual), "g": g},
        {
            "print_time": False,
            "iteration_callback": settled,
            "hess_lag": _gauss_newton_hessian(w, residual, g.shape[0]),
            "ipopt": {
                "print_level": 0,
                "max_iter": max_iter,
                "tol": 1e-9,
                "sb": "yes",
                "max_cpu_time": MAX_CPU_S,
                **ACCEPTABLE,
                **LINEAR_SOLVER,
                **({} if second_order_corrections else NO_SECOND_ORDER_CORRECTIONS),
            },
        },
    )
    sol = solver(x0=_start(stage, x_init, nodes_init), lbg=lbg, ubg=ubg)
    stats = solver.stats()
    wv = np.asarray(sol["x"], float).ravel()
    success, message = bool(stats.get("success", False)), str(stats.get("return_status", ""))
    if settled.settled:
        success, message = (
            True,
            f"objective settled (to {SETTLED_REL:g} over {SETTLED_ITERATIONS} iterations)",
        )
    obj = float(sol["f"])
    if success and np.isfinite(wv).all():
        n_states = sum(x.numel() for x in xs_vars)  # w: the states, the nodes, their curvature, the lifts
        movable = np.ones(wv.size, bool)
        movable[n_states : n_states + 2 * nodes.numel()] = False  # the moment nodes and their curvature
        wv, left = feasible(solver, wv, lbg, ubg, movable)
        obj = float(solver.get_function("nlp_f")(wv, []))
        if left > FEASIBLE_TOL:
            success, message = False, f"{message}, but the constraints could not be met (left {left:.1e})"
    states, pos = [], 0
    for s in stage.subphases:
        size = 2 * s.model.n * len(s.time_s)
        states.append(wv[pos : pos + size].reshape(len(s.time_s), 2 * s.model.n))
        pos += size
    node_vals = wv[pos : pos + nodes.numel()].reshape(len(stage.joint_names), len(stage.node_times_s)).T
    if not np.isfinite(obj) or not np.isfinite(wv).all():
        raise GaitlabError(
            f"the {stage.name} fit diverged (non-finite states); check the trial's "
            "joint centres and anthropometrics"
        )
    tv = np.asarray(
        ca.Function("terms", [w], [ca.vertcat(*[ca.sumsqr(t) for t in terms.values()])])(wv), float
    )
    return StageResult(
        tuple(states),
        node_vals,
        obj,
        int(stats.get("iter_count", -1)),
        success,
        message,
        time.perf_counter() - t0,
        dict(zip(terms.keys(), tv.ravel().tolist(), strict=True)),
    )


def feasible(
    solver: ca.Function, w: np.ndarray, lbg: list, ubg: list, movable: np.ndarray
) -> tuple[np.ndarray, float]:
    """(w moved onto lbg ≤ g(w) ≤ ubg, the largest violation left): least-norm Newton steps,
    w ← w − Jᵀ (J Jᵀ)⁻¹ r, over the equality rows and the inequality rows outside or within 1e-6 of
    their bound, until every violation is ≤ `FEASIBLE_TOL`. The steps move only the `movable`
    variables (the states and accelerations; the moment nodes stay where IPOPT put them) while that
    works: then every row couples only neighbouring instants, so the factorisation is cheap (with
    the nodes free each row reaches every node: 4× the fill, 5× the time). When a fresh step of
    those did not cut the violation 100-fold, the states alone cannot meet the constraints (the
    Continuous model's periodicity and event conditions leave them no freedom) and every variable
    moves from then on. J is factorised again only when a step did not cut the violation 100-fold:
    from an acceptable stop one factorisation serves (the first step leaves ~1e-7, the next
    ~1e-12). `solver`: the stage's nlpsol, whose own constraint functions are used."""
    jac_g, g_of = solver.get_function("nlp_jac_g"), solver.get_function("nlp_g")
    lb, ub = np.asarray(lbg, float), np.asarray(ubg, float)
    w = np.array(w, float)

    def violation(g: np.ndarray) -> float:
        return float(np.abs(g - np.clip(g, lb, ub)).max(initial=0.0))

    g = np.asarray(g_of(w, []), float).ravel()
    left, columns, step, fresh = violation(g), movable, None, False
    for _ in range(FEASIBLE_STEPS):
        if left <= FEASIBLE_TOL:
            break
        if step is None:
            step, fresh = _least_norm_step(jac_g(w, [])[1], g, lb, ub, columns), True
        w[columns] -= step(g)
        g = np.asarray(g_of(w, []), float).ravel()
        before, left = left, violation(g)
        if left > 0.01 * before:
            if fresh:
                columns = np.ones_like(movable)
            step = None
        fresh = False
    return w, left


def _least_norm_step(jac_dm: ca.DM, g: np.ndarray, lb: np.ndarray, ub: np.ndarray, movable: np.ndarray):
    """g ↦ −d = Jᵀ (J Jᵀ)⁻¹ r(g) for `feasible`, J the movable columns of the rows that are equalities or
    inequalities outside or within 1e-6 of a bound at g (those rows' targets: their bound)."""
    rows_nz, cols_nz = jac_dm.sparsity().get_triplet()
    jac = sp.csr_matrix((np.asarray(jac_dm.nonzeros()), (rows_nz, cols_nz)), shape=jac_dm.shape)[:, movable]
    at_lb, at_ub = (g - lb < 1e-6) & (lb < ub), (ub - g < 1e-6) & (lb < ub)
    rows = ((lb == ub) | at_lb | at_ub) & (jac.getnnz(axis=1) > 0)
    target = np.where(at_lb, lb, np.where(at_ub, ub, np.clip(g, lb, ub)))[rows]
    # The least-norm step d = −Jᵀ (J Jᵀ + εI)⁻¹ r from the augmented system [[I, Jᵀ], [J, −εI]]
    # [d; y] = [0; −r] (better conditioned than J Jᵀ itself), rows scaled to unit norm (the same
    # solution): ε = 1e-14, which keeps the system invertible where rows repeat each other (a closed
    # chain's held end), is then equally small against every row.
    scale = 1.0 / np.sqrt(np.asarray(jac[rows].multiply(jac[rows]).sum(axis=1)).ravel())
    jac = sp.diags(scale) @ jac[rows]
    n_rows, n_cols = jac.shape
    kkt = sp.bmat([[sp.identity(n_cols), jac.T], [jac, -1e-14 * sp.identity(n_rows)]], format="csc")
    lu = spla.splu(kkt)

    def step(g_now: np.ndarray) -> np.ndarray:
        return -lu.solve(np.r_[np.zeros(n_cols), -scale * (g_now[rows] - target)])[:n_cols]

    return step


def _gauss_newton_hessian(w, residual, n_g: int) -> ca.Function:
    """IPOPT's Lagrangian Hessian replaced by 2·λ_f·JᵀJ of the residuals (constraint curvature
    dropped): first derivatives only, so it builds and evaluates fast (README: 4 iterations). The
    exact curvature of the lifted equations of motion was tried (18 Dec 2026, compiled, checked
    against CasADi's own Hessian to 1e-14): PiG's DS and SS stages then did not converge in 300
    iterations (Gauss–Newton: 114 and 17)."""
    jac = ca.jacobian(residual, w)
    lam_f, lam_g, p = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", n_g), ca.MX.sym("p", 0)
    hess = ca.triu(2 * lam_f * ca.mtimes(jac.T, jac))
    return ca.Function(
        "nlp_hess_l", [w, p, lam_f, lam_g], [hess], ["x", "p", "lam_f", "lam_g"], ["hess_gamma_x_x"]
    )
