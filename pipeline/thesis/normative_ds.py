"""The DS model (thesis §5.3–5.5, Table 5.1) fitted to Winter's normal double support.

Winter's 0→10 % (lead leg) and 50→60 % (trailing leg) of the cycle on the thesis's 0.09 s (§5.4),
segment angles from the joint angles with the HAT vertical (`gaitlab.pipeline.thesis.normative_targets`),
the DS model of `gaitlab.pipeline.models.ladder.build("ds")` (Table 4.3's segments, heel 0.05 m behind the
ankle), fitted by the fit's multiple shooting (`solve_stage`; shooting nodes every 5 ms, 6 moment
nodes per joint as §5.4.1, the smoothness prior and the Winter-moment ridge of
`gaitlab.pipeline.thesis.normative_ladder`). Sub-phases:
  - ds1 (§5.3.1): the lead foot rolls on its heel (the pivot), the trailing MET held on the floor
    (closed chain), until Winter's lead foot comes within 2° of flat (docs/fits.md's rule);
  - ds2 (§5.3.2): the lead foot flat (its mass on the floor), chain lead ankle → trailing MET.
The thesis's ds3 (trailing toe rocker) and its trailing-MET moment are NOT modelled: the MET is a
free pivot, as in the subject fit (docs/fits.md). The held MET is where Winter's angles put it on
average over the window (they do not keep it still exactly).

    fit_normal_ds(moment_sd_Nm=50.0) -> NormalFit      python -m gaitlab.pipeline.thesis.normative_ds
"""

from __future__ import annotations

import math
import sys
import time

import casadi as ca
import numpy as np

from gaitlab.pipeline.dynamics import symbolic_chain as sc
from gaitlab.pipeline.dynamics.chain_model import Chain
from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.fit import moment_basis
from gaitlab.pipeline.fit.multiple_shooting import Stage, SubPhase, grf_function, solve_stage
from gaitlab.pipeline.fit.phase_models import PhaseModel
from gaitlab.pipeline.fit.sum_model import knee_constraints
from gaitlab.pipeline.models.description import LadderModel
from gaitlab.pipeline.models.ladder import build
from gaitlab.pipeline.thesis import normative_ladder as nl
from gaitlab.pipeline.thesis.normative_targets import NormalTargets, normal_targets

LEAD_PERCENT, TRAIL_PERCENT = (0.0, 10.0), (50.0, 60.0)
STEP_S, N_NODES, FLAT_MARGIN_DEG = 0.005, 6, 2.0
# thesis Table 5.1 (thesis.txt lines 1671-1685): RMS in degrees / N·m / %BW
THESIS_DS = {
    "angles": {
        "lead_foot": 1.85,
        "lead_tibia": 0.55,
        "lead_femur": 0.76,
        "hat": 0.03,
        "trail_foot": 1.11,
        "trail_tibia": 1.70,
        "trail_femur": 0.39,
    },
    "moments": {
        "lead_ankle": 22.66,
        "lead_knee": 19.87,
        "lead_hip": 10.53,
        "trail_ankle": 7.04,
        "trail_knee": 16.04,
        "trail_hip": 22.64,
    },
    "grf": {"lead_y": 0.67, "lead_x": 0.25, "trail_y": 3.76, "trail_x": 1.51},
}


def _phase(model: LadderModel, first: int, tag: str) -> PhaseModel:
    """Links first…6 of the DS chain (the massless toe left out), closed at the trailing MET."""
    segs = model.chain.segments[first:7]
    joints = tuple(None if j == "lead_heel" else j for j in model.joint_names[first:7])
    return PhaseModel(
        f"ds_{tag}",
        Chain(segs, model.chain.gravity_m_s2),  # the ladder's own links
        tuple(-o for o in model.angle_offset_rad[first:7]),
        (None,) * (len(segs) + 1),
        joints,
        tuple(0.0 if j is None else 1.0 for j in joints),
        closed=True,
        hat_index=[s.name for s in segs].index("hat"),
        fixed_segments=("lead_foot",) if first else (),
        static_mass_kg=sum(s.m_kg for s in model.chain.segments[:first]),
    )


def _targets(model: LadderModel, time_s: np.ndarray) -> NormalTargets:
    flat = math.degrees(float(model.extras["lead_foot_flat_rad"]) - model.angle_offset_rad[0])
    return normal_targets(time_s, float(time_s[-1]), flat, LEAD_PERCENT, TRAIL_PERCENT)


def _chain_angles(sub: SubPhase, targets: NormalTargets, idx: np.ndarray) -> np.ndarray:
    return np.stack(
        [
            np.radians(targets.angles_deg[n][idx]) - off
            for n, off in zip(sub.model.segment_names, sub.model.angle_offset_rad, strict=True)
        ],
        axis=1,
    )


def build_ds_stage(
    model: LadderModel, time_s: np.ndarray, targets: NormalTargets, moment_sd_Nm: float | None
) -> tuple[Stage, float]:
    """The ds1 → ds2 stage; returns (stage, foot-flat instant s)."""
    foot = targets.angles_deg["lead_foot"]
    flat_k = (
        int(np.flatnonzero(foot <= targets.foot_flat_deg + FLAT_MARGIN_DEG)[0])
        if np.any(foot <= targets.foot_flat_deg + FLAT_MARGIN_DEG)
        else len(time_s) - 1
    )
    flat_k = min(max(flat_k, 2), len(time_s) - 3)
    heel_flat = float(model.extras["lead_foot_flat_rad"])
    heel_foot = model.chain.segments[0]
    ankle = (-heel_foot.l_m * math.sin(heel_flat), heel_foot.l_m * math.cos(heel_flat))
    ds1 = SubPhase(_phase(model, 0, "heel_rocker"), time_s[: flat_k + 1], (0.0, 0.0))
    th = _chain_angles(ds1, targets, np.arange(len(time_s)))
    mets = np.array([sc.joint_positions(ds1.model.chain, list(row), (0.0, 0.0), sc.NUMPY)[-1] for row in th])
    closure = (float(np.mean(mets[:, 0])), float(np.mean(mets[:, 1])))
    held = {"lead_foot": math.radians(targets.foot_flat_deg)}
    subs = (
        SubPhase(ds1.model, ds1.time_s, (0.0, 0.0), closure),
        SubPhase(_phase(model, 1, "foot_flat"), time_s[flat_k:], ankle, closure, fixed_angles_rad=held),
    )
    joints = tuple(j for j in subs[0].model.joint_names if j)
    nodes = moment_basis.node_times(float(time_s[0]), float(time_s[-1]), N_NODES)
    mass = sum(s.m_kg for s in model.chain.segments)
    node_t = normal_targets(nodes, float(time_s[-1]), targets.foot_flat_deg, LEAD_PERCENT, TRAIL_PERCENT)
    reference = np.stack([nl.winter_sign(j) * mass * node_t.moments_Nm_kg[j] for j in joints], axis=1)
    stage = Stage(
        "ds", subs, joints, nodes, nl.PRIOR_SD_NM, 2, moment_sd_Nm, mass * model.chain.gravity_m_s2, reference
    )
    return stage, float(time_s[flat_k])


def fit_normal_ds(moment_sd_Nm: float | None = nl.MOMENT_SD_NM, max_iter: int = 200) -> nl.NormalFit:
    """Fit the DS model to Winter's double support (module docstring)."""
    model = build("ds")
    time_s = np.round(np.arange(0.0, model.duration_s + 1e-9, STEP_S), 9)
    targets = _targets(model, time_s)
    stage, flat_s = build_ds_stage(model, time_s, targets, moment_sd_Nm)
    tracked = {
        ("segment_angles_deg", n, ""): (targets.angles_deg[n], targets.sd_deg[n])
        for n in sorted({n for s in stage.subphases for n in s.model.segment_names})
    }
    x0 = []
    for sub in stage.subphases:
        idx = np.searchsorted(time_s, sub.time_s - 1e-9)
        th = _chain_angles(sub, targets, idx)
        x0.append(np.concatenate([th, np.gradient(th, sub.time_s, axis=0)], axis=1))
    assert stage.reference_nodes_Nm is not None, "build_ds_stage sets Winter's nodes"
    t0 = time.perf_counter()
    res = solve_stage(stage, tracked, x0, stage.reference_nodes_Nm, max_iter=max_iter, extra=knee_constraints)
    angles, _, moments = nl.predicted(stage, res.states, res.nodes_Nm)
    grf = _grf(stage, res)
    rms_deg = {k[1]: nl.rms(angles[k[1]] - m) for k, (m, sd) in tracked.items()}
    rms_sd = {k[1]: nl.rms((angles[k[1]] - m) / sd) for k, (m, sd) in tracked.items()}
    mass = stage.weight_N / model.chain.gravity_m_s2
    moment_rms = {
        j: nl.rms(nl.winter_sign(j) * moments[:, i] - mass * targets.moments_Nm_kg[j])
        for i, j in enumerate(stage.joint_names)
    }
    winter_grf = _winter_grf(time_s)
    grf_rms = {k: nl.rms(grf[k] - winter_grf[k]) for k in winter_grf}
    return nl.NormalFit(
        "ds",
        rms_deg,
        rms_sd,
        float(sum(rms_sd.values())),
        moment_rms,
        grf_rms,
        flat_s,
        res.success,
        res.iterations,
        time.perf_counter() - t0,
        res.message,
    )


def _grf(stage: Stage, res) -> dict:
    """Lead and trailing GRF (%BW) at the tracked instants (closure force = trailing contact)."""
    rows = []
    body_weight = stage.weight_N
    for j, (sub, x) in enumerate(zip(stage.subphases, res.states, strict=True)):
        sl = slice(0 if j == 0 else 1, None)
        m = moment_basis.evaluate(stage.node_times_s, res.nodes_Nm, sub.time_s[sl])
        f = grf_function(sub, stage.joint_names, body_weight)
        rows += [np.asarray(f(ca.DM(xk), ca.DM(mk)), float).ravel() for xk, mk in zip(x[sl], m, strict=True)]
    g = np.array(rows)
    return {"lead_x": g[:, 0], "lead_y": g[:, 1], "trail_x": g[:, 2], "trail_y": g[:, 3]}


def _winter_grf(time_s: np.ndarray) -> dict:
    lead = normal_targets(time_s, float(time_s[-1]), 0.0, LEAD_PERCENT, TRAIL_PERCENT).grf_percent_bw
    trail = normal_targets(time_s, float(time_s[-1]), 0.0, TRAIL_PERCENT, LEAD_PERCENT).grf_percent_bw
    return {"lead_x": lead["x"], "lead_y": lead["y"], "trail_x": trail["x"], "trail_y": trail["y"]}


def implied_total_grf_percent_bw() -> tuple[np.ndarray, np.ndarray]:
    """(implied, measured) total vertical GRF (%BW) over double support: Σ m (a_y + g) of the DS
    chain moved through Winter's segment angles (HAT vertical, heel pivot, 1 ms central differences
    of the spline-interpolated angles), and Winter's lead + trailing vertical GRF. A check of the
    targets themselves: a fit that follows the angles cannot have a GRF far from the implied one."""
    model = build("ds")
    time_s = np.round(np.arange(0.0, model.duration_s + 1e-9, 0.001), 9)
    targets = _targets(model, time_s)
    stage, _ = build_ds_stage(model, time_s, targets, None)
    sub = stage.subphases[0]
    p = sub.model.chain
    th = _chain_angles(sub, targets, np.arange(len(time_s)))
    cm_y = np.array(
        [
            sum(
                m * c[1]
                for m, c in zip(p.m_kg, sc.cm_positions(p, list(r), (0.0, 0.0), sc.NUMPY), strict=True)
            )
            for r in th
        ]
    )
    acc = np.gradient(np.gradient(cm_y, time_s), time_s)
    implied = 100.0 * (acc + sum(p.m_kg) * p.gravity_m_s2) / stage.body_weight_N
    winter = _winter_grf(time_s)
    return implied[1:-1], (winter["lead_y"] + winter["trail_y"])[1:-1]


def format_ds(fit: nl.NormalFit) -> list[str]:
    """Table 5.1, ours beside the thesis's."""
    lines = [
        (
            f"ds: cost (Eq. 4.22) {fit.cost:.3f} SD, lead foot flat at {fit.heel_rise_s:.3f} s, IPOPT "
            f"{'converged' if fit.success else 'NOT converged (' + fit.message + ')'} in {fit.iterations} it, "
            f"{fit.wall_s:.1f} s"
        ),
        f"  {'RMS (Table 5.1)':<34}{'ours':>6}  {'thesis':>6}",
    ]
    for n, v in fit.rms_deg.items():
        lines.append(
            nl.table_row(f"segment angle {n} (°) [{fit.rms_sd[n]:.2f} SD]", v, THESIS_DS["angles"].get(n))
        )
    for j, v in fit.moment_rms_Nm.items():
        lines.append(nl.table_row(f"moment {j} (N·m)", v, THESIS_DS["moments"].get(j)))
    for k, v in fit.grf_rms_percent_bw.items():
        lines.append(nl.table_row(f"GRF {k} (%BW)", v, THESIS_DS["grf"].get(k)))
    means = fit.mean()
    lines.append(
        f"  means: angles {means[0]:.2f}° (thesis 0.91), moments {means[1]:.2f} N·m (thesis 16.46), "
        f"GRF {means[2]:.2f} %BW (thesis 1.55)"
    )
    return lines


def main(argv: list[str] | None = None) -> int:
    try:
        sd = nl.moment_sd_from_text(argv[0] if argv else str(nl.MOMENT_SD_NM))
        print("\n".join(format_ds(fit_normal_ds(sd))))
        implied, measured = implied_total_grf_percent_bw()
        print(
            f"Winter's angles (HAT vertical) on this chain imply a total vertical GRF of "
            f"{implied.min():.0f}–{implied.max():.0f} %BW (mean {implied.mean():.0f}) over double support; "
            f"Winter measured {measured.min():.0f}–{measured.max():.0f} %BW (mean {measured.mean():.0f})"
        )
    except GaitlabError as err:
        print(f"normative_ds: error: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
