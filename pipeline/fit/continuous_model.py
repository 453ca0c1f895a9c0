"""The Continuous model (thesis Appendix A.8, made exact): double and single support in ONE
optimisation, single support starting from double support's terminal state.

- One stage with sub-phases DS (closed chain) → SS foot flat → SS heel rise; states are continuous
  through toe-off (the trailing foot is released with its velocity) and moments are one not-a-knot
  spline through the DS nodes (6) and SS nodes (21), so they are continuous too.
- The double→single switch is where the trailing foot's GRF reaches zero: λ_y = 0 AND λ_x = 0 at
  the switch (an unloaded foot carries no friction), with λ_y ≥ 0 (the floor cannot pull) at every
  DS node. The switch instant itself is the trial's toe-off (the time grid is the data's frames).
- Periodicity as CONSTRAINTS (the thesis used a 500 penalty on angles; its moments were continuous
  over the whole cycle, A.8 "except with the joint moments"): the half cycle ends in the mirrored
  state it began in: each DS-start segment angle and angular velocity equals its mirror at the end
  of single support (lead ↔ trail, HAT ↔ HAT; a segment held flat at one end, e.g. a lead foot
  that lands flat, makes its mirror flat and at rest at the other), and each reported joint moment
  at DS start equals its mirror at SS end (lead_ankle(DS start) = trail_ankle(SS end), …, hips too).
- Heel strike without a jump: the lead foot's GRF at the first DS node is 0 (less the weight of a
  foot that lands flat). With states and moments mirrored, the DS chain then has the SS-end
  accelerations, so the trailing foot takes over exactly the stance foot's load: GRF continuous at
  FC1 and FC2. Why this is physical (and the data's own jumps): docs/fits.md.
Constraints refer to the first and last sub-phases and to names, not to a number of DS sub-phases
or joints.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.fit import sum_model
from gaitlab.pipeline.fit.multiple_shooting import (
    GRF_ROWS,
    Stage,
    StageResult,
    SubPhase,
    node_grf,
    solve_stage,
)
from gaitlab.pipeline.fit.targets import Targets

MIRROR = {
    "lead_foot": "trail_foot",
    "lead_tibia": "trail_tibia",
    "lead_femur": "trail_femur",
    "hat": "hat",
    "trail_femur": "lead_femur",
    "trail_tibia": "lead_tibia",
    "trail_foot": "lead_foot",
}


# Second-difference prior of the Continuous model's moment nodes (N·m): weaker than the Sum model's
# 5 N·m. GRF is tracked under both feet, which identifies the moments, and with periodicity and
# the contact constraints the 5 N·m prior is what holds the GRF fit back (docs/fits.md: measured).
PRIOR_SD_NM = 15.0


def continuous_stage(
    t: Targets, seg: dict, hat_m: float, cfg: sum_model.FitSettings, prior_sd_Nm: float | None = PRIOR_SD_NM
) -> Stage:
    """DS (with the toe rocker when the trial shows one, §5.3.3) then SS as one stage."""
    ds = sum_model.ds_stage(t, seg, hat_m, cfg)
    ss = sum_model.ss_stage(t, seg, hat_m, cfg)
    nodes = np.r_[ds.node_times_s, ss.node_times_s[1:]]
    stage = Stage(
        "continuous",
        ds.subphases + ss.subphases,
        ds.joint_names,
        nodes,
        prior_sd_Nm,
        sum_model.steps_per_frame(t, cfg),
        cfg.ds_magnitude_sd_Nm,
        cfg.body_weight_N,
    )
    return sum_model.with_id_ridge(stage, t, cfg)


def _angle_and_rate(sub: SubPhase, xv, name: str, col: int):
    """(φ, ω) of contract segment `name` at node `col`: a chain link's state, or a held segment's
    angle at rest; None when the sub-phase does not have that segment."""
    names = sub.model.segment_names
    if name in names:
        i = names.index(name)
        return xv[i, col] + sub.model.angle_offset_rad[i], xv[sub.model.n + i, col]
    if name in sub.fixed_angles_rad:
        return sub.fixed_angles_rad[name], 0.0
    return None


def _mirror_constraints(stage: Stage, xs_vars) -> list:
    """DS-start angle and angular velocity of every segment = its mirror's at SS end (a segment held
    flat at one end, e.g. a lead foot that lands flat, makes its mirror flat and at rest there)."""
    first, last = stage.subphases[0], stage.subphases[-1]
    g = []
    for name, mirror in MIRROR.items():
        a = _angle_and_rate(first, xs_vars[0], name, 0)
        b = _angle_and_rate(last, xs_vars[-1], mirror, -1)
        if (
            a is None
            or b is None
            or (name not in first.model.segment_names and mirror not in last.model.segment_names)
        ):
            continue  # both held: constants, nothing to optimise
        g += [a[0] - b[0], a[1] - b[1]]
    return g


def _ds_count(stage: Stage) -> int:
    """Number of leading double-support sub-phases (ds_heel_rocker, ds, ds_toe_rocker …)."""
    k = 0
    while k < len(stage.subphases) and stage.subphases[k].model.name.startswith("ds"):
        k += 1
    if k == 0 or k == len(stage.subphases):
        raise GaitlabError("the Continuous stage needs double support followed by single support")
    return k


def _trail_grf(stage: Stage, xs_vars, node_accels) -> ca.MX:
    """(k, 2) trailing-foot GRF (%BW; x, y) at every double-support node, sub-phases in order
    (a shared boundary node once)."""
    rows = []
    for j in range(_ds_count(stage)):
        sub = stage.subphases[j]
        g = node_grf(stage, sub, xs_vars[j], node_accels[j], slice(0 if j == 0 else 1, None))
        rows.append(g[[GRF_ROWS[("grf_percent_bw", "trail", c)] for c in "xy"], :].T)
    return ca.vertcat(*rows)


def lead_pivot_grf(stage: Stage, xs_vars, node_accels) -> ca.MX:
    """(2,) the lead foot's GRF (%BW) at the first double-support node, less the weight of any lead
    foot already resting flat: what the heel takes at the instant of contact."""
    sub = stage.subphases[0]
    g = node_grf(stage, sub, xs_vars[0], node_accels[0], [0])
    rest = 100.0 * sub.model.static_mass_kg * sub.model.chain.gravity_m_s2 / stage.weight_N
    return ca.vertcat(
        g[GRF_ROWS[("grf_percent_bw", "lead", "x")], 0],
        g[GRF_ROWS[("grf_percent_bw", "lead", "y")], 0] - rest,
    )


MIRROR_JOINT = {
    "lead_ankle": "trail_ankle",
    "lead_knee": "trail_knee",
    "lead_hip": "trail_hip",
    "trail_hip": "lead_hip",
    "trail_knee": "lead_knee",
    "trail_ankle": "lead_ankle",
}


def mirrored_moment_pairs(stage: Stage) -> list[tuple[int, float, int, float]]:
    """[(stage joint i, its sign at DS start, mirror joint j, its sign at SS end)]: every joint
    actuated in the first sub-phase whose mirror is actuated in the last (reported moment = sign ·
    node, contract convention: moment on the distal segment, anticlockwise +)."""
    first, last = stage.subphases[0].model, stage.subphases[-1].model
    pairs = []
    for name, mirror in MIRROR_JOINT.items():
        if name in first.joint_names and mirror in last.joint_names and mirror in stage.joint_names:
            pairs.append(
                (
                    stage.joint_names.index(name),
                    first.moment_sign[first.joint_names.index(name)],
                    stage.joint_names.index(mirror),
                    last.moment_sign[last.joint_names.index(mirror)],
                )
            )
    return pairs


def _moment_periodicity(stage: Stage, nodes) -> list:
    """Each reported moment at DS start equals its lead↔trail mirror at SS end (App. A.8: the
    thesis's Continuous model made the moments continuous over the whole cycle). The spline passes
    through its nodes, so the first and last node rows are the moments at those instants."""
    return [si * nodes[0, i] - sj * nodes[-1, j] for i, si, j, sj in mirrored_moment_pairs(stage)]


def constraints(stage: Stage, xs_vars, nodes, node_accels):
    """(g, lbg, ubg) added to the shooting NLP:
    - periodicity (= 0): mirrored segment angles and angular velocities, and mirrored moments;
    - heel strike without a jump (= 0): the lead foot's GRF at the first DS node is 0 (it was the
      swing foot a frame before; with states and moments mirrored this makes every GRF
      continuous at foot contact, FC1 and FC2);
    - toe-off (= 0): the trailing foot's GRF, both components, is 0 at the switch (an unloaded foot
      carries no friction), and its vertical GRF is ≥ 0 at every DS node before it;
    - no knee hyperextension (≥ 0)."""
    periodic = _mirror_constraints(stage, xs_vars) + _moment_periodicity(stage, nodes)
    contact = [lead_pivot_grf(stage, xs_vars, node_accels)]
    trail = _trail_grf(stage, xs_vars, node_accels)
    k = trail.shape[0]
    fy, fx_switch = trail[:, 1], trail[k - 1, 0]
    knee_g, knee_lb, knee_ub = sum_model.knee_constraints(stage, xs_vars, nodes)
    g = periodic + contact + [fy, fx_switch] + knee_g
    lbg = [0.0] * len(periodic) + [0.0, 0.0] + [0.0] * k + [0.0] + knee_lb
    ubg = [0.0] * len(periodic) + [0.0, 0.0] + [np.inf] * (k - 1) + [0.0] + [0.0] + knee_ub
    return g, lbg, ubg


def fit_continuous(
    t: Targets,
    seg: dict,
    hat_m: float,
    cfg: sum_model.FitSettings,
    stage: Stage | None = None,
    start_scale: float = 0.0,
    seed: int = 0,
) -> tuple[Stage, StageResult]:
    """One solve from the trial's kinematics (`start_scale` > 0: a seeded perturbed start, as
    `sum_model.fit_stage`; `gaitlab bench fit` uses them for its quality yardstick)."""
    stage = stage or continuous_stage(t, seg, hat_m, cfg)
    x0 = sum_model.perturbed(sum_model.initial_states(stage, t), start_scale, seed)
    nodes0 = sum_model.initial_nodes(stage, t)
    res = solve_stage(
        stage,
        sum_model.tracked_targets(stage, t, cfg.groups),
        x0,
        nodes0,
        max_iter=max(cfg.max_iter, 200),
        extra=constraints,
        second_order_corrections=True,  # multiple_shooting.NO_SECOND_ORDER_CORRECTIONS: PiG 51 vs 60 it
    )
    return stage, res
