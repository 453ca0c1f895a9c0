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

from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.fit import moment_basis
from gaitlab.pipeline.fit import symbolic_chain as sc
from gaitlab.pipeline.fit.phase_models import PhaseModel


MAX_CPU_S = 120.0   # IPOPT stops (and says so) rather than hang on a pathological trial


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
    magnitude_sd_Nm: float | None = None  # ridge on node values (closed chains: moments that only
                                          # load the loop are otherwise free)
    body_weight_N: float | None = None    # needed to track GRF in % body weight
    reference_nodes_Nm: np.ndarray | None = None  # (n_nodes, n_joints) centre of the magnitude ridge
                                                  # (None: 0); the normal-data ladder pulls to Winter's


@dataclass(frozen=True)
class StageResult:
    states: tuple[np.ndarray, ...]     # per sub-phase (N+1, 2n): θ then ω (rad, rad/s)
    nodes_Nm: np.ndarray               # (n_nodes, n_joints) chain convention
    objective: float
    iterations: int
    success: bool
    message: str
    wall_s: float
    terms: dict = field(default_factory=dict)   # channel key -> mean squared normalised error


def point_expressions(sub: SubPhase, theta, bk: sc.Backend) -> dict[str, tuple]:
    """Contract joint centres (m) of a sub-phase as functions of θ (fixed points as constants)."""
    m = sub.model
    joints = sc.joint_positions(m.params, theta, sub.pivot_m, bk)
    out = {name: pt for name, pt in zip(m.point_names, joints) if name}
    out["hat_cm"] = sc.cm_positions(m.params, theta, sub.pivot_m, bk)[m.hat_index]
    for name, link, along, normal in m.attached_points:
        x, y = joints[link]
        ux, uy = -bk.sin(theta[link]), bk.cos(theta[link])
        out[name] = (x + along * ux - normal * uy, y + along * uy + normal * ux)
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
    """Map stage moments (n_joints,) onto the sub-phase chain's joints (0 at a free pivot and at a
    joint the stage does not actuate)."""
    return [m_vec[joint_names.index(j)] if j in joint_names else 0.0 for j in sub.model.joint_names]


def _linear_system(sub: SubPhase, th, om, chain_m):
    """(A, rhs) of the chain's acceleration equations (Eq. 3.13 / 5.4), CasADi SX."""
    p, n = sub.model.params, sub.model.n
    b_mat, bias = sc.mass_matrix_and_bias(p, th, om, sc.CASADI)
    q = sc.generalised_forces(chain_m, n)
    rows = [list(b_mat[k]) for k in range(n)]
    rhs = [q[k] - bias[k] for k in range(n)]
    if sub.model.closed:
        f = sc.end_constraint_jacobian(p, th, sc.CASADI)
        rows = [rows[k] + [-f[0][k], -f[1][k]] for k in range(n)]
        rows += [list(f[0]) + [0.0, 0.0], list(f[1]) + [0.0, 0.0]]
        us = [(-ca.sin(t), ca.cos(t)) for t in th]
        rhs += [sum(p.l_m[j] * us[j][0] * om[j] ** 2 for j in range(n)),
                sum(p.l_m[j] * us[j][1] * om[j] ** 2 for j in range(n))]
    a = ca.vertcat(*[ca.horzcat(*r) for r in rows])
    return a, ca.vertcat(*rhs)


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
    fx, fy = sc.total_ground_force(sub.model.params, th, om, alpha, sc.CASADI, sub.model.static_mass_kg)
    lam = (sol_sym[n], sol_sym[n + 1]) if sub.model.closed else (0.0, 0.0)
    scale = 100.0 / body_weight_N
    force = ca.Function("force", [xs, sol_sym], [ca.vertcat((fx - lam[0]) * scale, (fy - lam[1]) * scale,
                                                            lam[0] * scale, lam[1] * scale)])
    x, m = ca.MX.sym("x", 2 * n), ca.MX.sym("m", nj)
    a_mx, rhs_mx = system(x, m)
    return ca.Function("grf", [x, m], [force(x, ca.solve(a_mx, rhs_mx, "qr"))])


GRF_ROWS = {("grf_percent_bw", "lead", "x"): 0, ("grf_percent_bw", "lead", "y"): 1,
            ("grf_percent_bw", "trail", "x"): 2, ("grf_percent_bw", "trail", "y"): 3}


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
        mu, sd = np.asarray(mu[offset:offset + nk], float), np.asarray(sd[offset:offset + nk], float)
        ok = np.isfinite(mu) & np.isfinite(sd) & (sd > 0)
        mean[r, ok], weight[r, ok] = mu[ok], 1.0 / sd[ok]
        counts.append(int(ok.sum()))
    return mean, weight, counts


def _sub_predictions(stage: Stage, sub: SubPhase, xv, nodes, first: int, kin_keys, grf_keys):
    """(len(kin_keys) + len(grf_keys), nk) predicted channels of one sub-phase at its tracked nodes."""
    nk = len(sub.time_s) - first
    rows = []
    if kin_keys:
        rows.append(channel_function(sub, kin_keys).map(nk)(xv[: sub.model.n, first:]))
    if grf_keys:
        if not stage.body_weight_N:
            raise GaitlabError("tracking GRF needs the body weight; give the subject's mass")
        b = moment_basis.basis(stage.node_times_s, sub.time_s[first:])     # (nk, n_nodes)
        m_nodes = ca.mtimes(nodes.T, ca.DM(b.T))                          # (n_joints, nk)
        grf = grf_function(sub, stage.joint_names, stage.body_weight_N).map(nk)(xv[:, first:], m_nodes)
        rows.append(grf[[GRF_ROWS[k] for k in grf_keys], :])
    return ca.vertcat(*rows)


def _tracking_residuals(stage: Stage, xs_vars, nodes, targets: dict) -> dict:
    """Per channel key: residual vector r with Σ r² = mean over tracked nodes of
    ((prediction − mean)/SD)² (the square of Eq. 4.21's RMS)."""
    keys = sorted(targets)
    parts: dict = {k: [] for k in keys}
    counts, offset = dict.fromkeys(keys, 0), 0
    for j, (sub, xv) in enumerate(zip(stage.subphases, xs_vars)):
        first = 0 if j == 0 else 1   # a sub-phase's first node is the previous one's last
        nk = len(sub.time_s) - first
        avail = _available(sub)
        kin_keys = [k for k in keys if k in avail]
        grf_keys = [k for k in keys if k in GRF_ROWS]
        sub_keys = kin_keys + grf_keys
        mean, weight, cnt = _target_rows(sub_keys, targets, offset, nk)
        for key, c in zip(sub_keys, cnt):
            counts[key] += c
        pred = _sub_predictions(stage, sub, xv, nodes, first, kin_keys, grf_keys)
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


def _continuity(stage: Stage, xs_vars, nodes) -> list:
    """Shooting gaps: RK4 of each interval minus the next node's state (must be 0)."""
    g = []
    for sub, xv in zip(stage.subphases, xs_vars):
        nk = len(sub.time_s) - 1
        F = rk4_interval_function(sub, stage.joint_names, stage.n_sub).map(nk)
        inst = rk4_instants(sub.time_s, stage.n_sub)                    # (nk, 2 n_sub + 1)
        b = moment_basis.basis(stage.node_times_s, inst.ravel())       # (nk·(2 n_sub+1), n_nodes)
        m_all = ca.mtimes(nodes.T, ca.DM(b.T))                         # (n_joints, nk·(2 n_sub+1))
        h = ca.DM(np.diff(sub.time_s) / stage.n_sub).T
        g.append(ca.vec(F(xv[:, :-1], m_all, h) - xv[:, 1:]))
    return g


def _links(stage: Stage, xs_vars) -> list:
    """Sub-phase j+1 starts in sub-phase j's final state; newly freed links from rest."""
    g = []
    for j in range(len(stage.subphases) - 1):
        a, b = stage.subphases[j], stage.subphases[j + 1]
        na, nb = a.model.n, b.model.n
        for i, name in enumerate(b.model.segment_names):
            if name in a.model.segment_names:
                ia = a.model.segment_names.index(name)
                g += [xs_vars[j + 1][i, 0] - xs_vars[j][ia, -1],
                      xs_vars[j + 1][nb + i, 0] - xs_vars[j][na + ia, -1]]
            else:
                held = a.fixed_angles_rad[name] - b.model.angle_offset_rad[i]
                g += [xs_vars[j + 1][i, 0] - held, xs_vars[j + 1][nb + i, 0]]
        for i, name in enumerate(a.model.segment_names):   # a link coming to rest (foot flat)
            if name not in b.model.segment_names and name in b.fixed_angles_rad:
                g += [xs_vars[j][i, -1] + a.model.angle_offset_rad[i] - b.fixed_angles_rad[name],
                      xs_vars[j][na + i, -1]]
    return g


def _closures(stage: Stage, xs_vars) -> list:
    """A closed chain starts with its far end on the held point and at rest there."""
    g = []
    for j, (sub, xv) in enumerate(zip(stage.subphases, xs_vars)):
        if not sub.model.closed or (j > 0 and stage.subphases[j - 1].model.closed):
            continue   # a closed chain continuing a closed one is closed already (no redundant rows)
        n = sub.model.n
        th = [xv[i, 0] for i in range(n)]
        end = sc.joint_positions(sub.model.params, th, sub.pivot_m, sc.CASADI)[-1]
        g += [end[0] - sub.closure_m[0], end[1] - sub.closure_m[1]]
        for row in sc.end_constraint_jacobian(sub.model.params, th, sc.CASADI):
            g.append(sum(row[i] * xv[n + i, 0] for i in range(n)))
    return g


# IPOPT stops early ("acceptable") once, for 5 iterations in a row, the objective changes by less than
# 1e-9 relative, the constraints hold to 1e-8 and the NLP error is ≤ 1e-3. Gauss–Newton converges only
# linearly on a non-zero-residual fit: PiG's DS stage had its objective to 8 digits by iteration 80 and
# spent 80 more polishing the dual infeasibility to 1e-9. Measured on the three real trials' fits
# (13 Dec 2026): objective within 5e-7 relative of the strict solve, moment nodes within 0.003 N·m,
# angles within 0.003°, 25–40 % fewer iterations.
ACCEPTABLE = {"acceptable_tol": 1e-3, "acceptable_constr_viol_tol": 1e-8, "acceptable_obj_change_tol": 1e-9,
              "acceptable_iter": 5}


def solve_stage(stage: Stage, targets: dict, x_init: list[np.ndarray], nodes_init: np.ndarray,
                max_iter: int = 100, bounds=None, extra=None) -> StageResult:
    """Fit one stage. targets: channel key -> (mean (n_tracked,), sd (n_tracked,)).

    x_init: per sub-phase (N+1, 2n); nodes_init: (n_nodes, n_joints). Deterministic.
    extra(stage, xs_vars, nodes) -> (g list, lbg list, ubg list): more constraints (Continuous model).
    """
    t0 = time.perf_counter()
    xs_vars = [ca.MX.sym(f"x{j}", 2 * s.model.n, len(s.time_s)) for j, s in enumerate(stage.subphases)]
    nodes = ca.MX.sym("nodes", len(stage.node_times_s), len(stage.joint_names))
    w = ca.vertcat(*[ca.vec(x) for x in xs_vars], ca.vec(nodes))
    eq = [*_continuity(stage, xs_vars, nodes), *_links(stage, xs_vars), *_closures(stage, xs_vars)]
    g = ca.vertcat(*eq)
    lbg, ubg = [0.0] * g.shape[0], [0.0] * g.shape[0]
    if extra is not None:
        g_x, lb_x, ub_x = extra(stage, xs_vars, nodes)
        g = ca.vertcat(g, *g_x)
        lbg, ubg = lbg + list(lb_x), ubg + list(ub_x)
    terms = _tracking_residuals(stage, xs_vars, nodes, targets)
    if not terms:
        raise GaitlabError(f"stage {stage.name}: no experimental channel to fit (all targets missing)")
    residual = ca.vertcat(*terms.values())
    if stage.prior_sd_Nm:
        residual = ca.vertcat(residual, prior_residuals(nodes, stage.prior_sd_Nm))
    if stage.magnitude_sd_Nm:
        centre = 0.0 if stage.reference_nodes_Nm is None else ca.DM(np.asarray(stage.reference_nodes_Nm, float))
        residual = ca.vertcat(residual, ca.vec(nodes - centre) / (stage.magnitude_sd_Nm * np.sqrt(nodes.numel())))
    hess = _gauss_newton_hessian(w, residual, g.shape[0])
    nlp = {"x": w, "f": ca.sumsqr(residual), "g": g}
    solver = ca.nlpsol("fit", "ipopt", nlp, {
        "print_time": False, "hess_lag": hess,
        "ipopt": {"print_level": 0, "max_iter": max_iter, "tol": 1e-9, "sb": "yes", "max_cpu_time": MAX_CPU_S,
                  **ACCEPTABLE}})
    w0 = np.concatenate([np.asarray(x, float).T.ravel(order="F") for x in x_init]
                        + [np.asarray(nodes_init, float).ravel(order="F")])
    lbw, ubw = (-np.inf, np.inf) if bounds is None else bounds
    sol = solver(x0=w0, lbg=lbg, ubg=ubg, lbx=lbw, ubx=ubw)
    stats = solver.stats()
    wv = np.asarray(sol["x"], float).ravel()
    states, pos = [], 0
    for s in stage.subphases:
        size = 2 * s.model.n * len(s.time_s)
        states.append(wv[pos:pos + size].reshape(len(s.time_s), 2 * s.model.n))
        pos += size
    node_vals = wv[pos:].reshape(len(stage.joint_names), len(stage.node_times_s)).T
    obj = float(sol["f"])
    if not np.isfinite(obj) or not np.isfinite(wv).all():
        raise GaitlabError(f"the {stage.name} fit diverged (non-finite states); check the trial's "
                           "joint centres and anthropometrics")
    term_values = ca.Function("terms", [w], [ca.vertcat(*[ca.sumsqr(t) for t in terms.values()])])
    tv = np.asarray(term_values(wv), float).ravel()
    return StageResult(tuple(states), node_vals, obj, int(stats.get("iter_count", -1)),
                       bool(stats.get("success", False)), str(stats.get("return_status", "")),
                       time.perf_counter() - t0, dict(zip(terms.keys(), tv.tolist())))


def _gauss_newton_hessian(w, residual, n_g: int) -> ca.Function:
    """IPOPT's Lagrangian Hessian replaced by 2·λ_f·JᵀJ of the residuals (constraint curvature
    dropped): first derivatives only, so it builds and evaluates fast (README: 4 iterations)."""
    jac = ca.jacobian(residual, w)
    lam_f, lam_g, p = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", n_g), ca.MX.sym("p", 0)
    hess = ca.triu(2 * lam_f * ca.mtimes(jac.T, jac))
    return ca.Function("nlp_hess_l", [w, p, lam_f, lam_g], [hess],
                       ["x", "p", "lam_f", "lam_g"], ["hess_gamma_x_x"])
