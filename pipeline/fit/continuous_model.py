"""The Continuous model (thesis Appendix A.8, made exact): double and single support in ONE
optimisation, single support starting from double support's terminal state.

- One stage with sub-phases DS (closed chain) → SS foot flat → SS heel rise; states are continuous
  through toe-off (the trailing foot is released with its velocity) and moments are one not-a-knot
  spline through the DS nodes (6) and SS nodes (21), so they are continuous too.
- The double→single switch is where the trailing foot's vertical GRF reaches zero: a constraint
  λ_y = 0 at the switch, with λ_y ≥ 0 (the floor cannot pull) at every DS node. The switch instant
  itself is the trial's toe-off (the time grid is the data's frames).
- Periodicity as a CONSTRAINT (the thesis used a 500 penalty): the half cycle ends in the mirrored
  state it began in: each DS-start segment angle and angular velocity equals its mirror at the end
  of single support (lead ↔ trail, HAT ↔ HAT, DS trailing foot ↔ SS stance foot).
"""
from __future__ import annotations

import casadi as ca
import numpy as np

from pipeline.fit import moment_basis
from pipeline.fit import sum_model
from pipeline.fit.multiple_shooting import GRF_ROWS, Stage, StageResult, grf_function, solve_stage
from pipeline.fit.targets import Targets

MIRROR = {"lead_foot": "trail_foot", "lead_tibia": "trail_tibia", "lead_femur": "trail_femur", "hat": "hat",
          "trail_femur": "lead_femur", "trail_tibia": "lead_tibia", "trail_foot": "lead_foot"}


def continuous_stage(t: Targets, seg: dict, hat_m: float, cfg: sum_model.FitSettings) -> Stage:
    ds = sum_model.ds_stage(t, seg, hat_m, cfg)
    ss = sum_model.ss_stage(t, seg, hat_m, cfg)
    nodes = np.r_[ds.node_times_s, ss.node_times_s[1:]]
    return Stage("continuous", ds.subphases + ss.subphases, ds.joint_names, nodes, cfg.prior_sd_Nm,
                 sum_model.steps_per_frame(t, cfg), cfg.ds_magnitude_sd_Nm, cfg.body_weight_N)


def _mirror_constraints(stage: Stage, xs_vars) -> list:
    first, last = stage.subphases[0], stage.subphases[-1]
    n0, n1 = first.model.n, last.model.n
    g = []
    for i, name in enumerate(first.model.segment_names):
        j = last.model.segment_names.index(MIRROR[name])
        phi0 = xs_vars[0][i, 0] + first.model.angle_offset_rad[i]
        phi1 = xs_vars[-1][j, -1] + last.model.angle_offset_rad[j]
        g += [phi0 - phi1, xs_vars[0][n0 + i, 0] - xs_vars[-1][n1 + j, -1]]
    return g


def _trail_vertical_grf(stage: Stage, xs_vars, nodes) -> ca.MX:
    """Trailing-foot vertical GRF (%BW) at every double-support node (sub-phases in order)."""
    rows = []
    for j, (sub, xv) in enumerate(zip(stage.subphases, xs_vars)):
        if not sub.model.name.startswith("ds"):
            break
        first = 0 if j == 0 else 1
        b = moment_basis.basis(stage.node_times_s, sub.time_s[first:])
        m = ca.mtimes(nodes.T, ca.DM(b.T))
        grf = grf_function(sub, stage.joint_names, stage.body_weight_N).map(len(sub.time_s) - first)(xv[:, first:], m)
        rows.append(grf[GRF_ROWS[("grf_percent_bw", "trail", "y")], :].T)
    return ca.vertcat(*rows)


def constraints(stage: Stage, xs_vars, nodes):
    """(g, lbg, ubg): periodicity (= 0), trailing vertical GRF ≥ 0 in DS and = 0 at the switch,
    no knee hyperextension."""
    periodic = _mirror_constraints(stage, xs_vars)
    fy = _trail_vertical_grf(stage, xs_vars, nodes)
    k = fy.shape[0]
    knee_g, knee_lb, knee_ub = sum_model.knee_constraints(stage, xs_vars, nodes)
    g = periodic + [fy] + knee_g
    lbg = [0.0] * len(periodic) + [0.0] * k + knee_lb
    ubg = [0.0] * len(periodic) + [np.inf] * (k - 1) + [0.0] + knee_ub
    return g, lbg, ubg


def fit_continuous(t: Targets, seg: dict, hat_m: float, cfg: sum_model.FitSettings,
                   stage: Stage | None = None) -> tuple[Stage, StageResult]:
    stage = stage or continuous_stage(t, seg, hat_m, cfg)
    x0 = sum_model.initial_states(stage, t)
    nodes0 = np.zeros((len(stage.node_times_s), len(stage.joint_names)))
    res = solve_stage(stage, sum_model.tracked_targets(stage, t, cfg.groups), x0, nodes0,
                      max_iter=max(cfg.max_iter, 200), extra=constraints)
    return stage, res
