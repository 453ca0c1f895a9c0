"""The single-support model ladder fitted to Winter's normal gait: thesis Table 4.8 / Figure 4.29.

Models 3, 3.1, 4 and 5 (`gaitlab.pipeline.models.ladder.build`, the thesis's own segment tables 4.1–4.4 for
its 1.80 m, 80 kg subject) are fitted to Winter's mean single-support segment angles
(`gaitlab.pipeline.thesis.normative_targets`: HAT vertical, 10→50 % stance and 60→100 % swing of Winter's
cycle on the thesis's 0.36 s, §4.5) with the fit's direct multiple shooting
(`gaitlab.pipeline.fit.multiple_shooting.solve_stage`, CasADi + IPOPT; shooting nodes every 10 ms, two
RK4 steps each). Cost: Eqs 4.21–4.22 in their least-squares form, Σ over segments of
mean((φ_sim − φ̄)/σ)², with 21 moment nodes per free joint (§4.5.1) and the weak second-difference
prior of docs/fits.md (5 N·m); no knee hyperextension as a constraint (§4.6.2's penalty, exact).

How each model becomes multiple-shooting sub-phases (no holds in the shooting equations):
  - model3: shank/foot, thigh, HAT on a free ground pivot; its shank tracks Winter's tibia.
  - model3.1: the static foot (unlimited ground moment, §4.7) is the ground itself: the chain
    tibia, femur, HAT pivots at the ankle, the foot's mass rests on the floor (its GRF counts it).
  - model4 / model5: foot flat (as model3.1, plus the swing leg in Model 5) → heel rise (the whole
    chain pivoting at the MET, the foot starting from rest at its flat angle). The thesis releases
    the foot when the COP reaches the MET (§4.4.2); here the switch is at the instant Winter's
    foot angle is 3° below flat (docs/fits.md's rule), fixed, not optimised.
The foot is tracked in Models 4 and 5 (constant at its flat angle before heel rise), not in 3/3.1.

GRF (%BW of the model's weight, stance foot, Winter_normal_BioMAC means) and joint moments (N·m,
Winter_normal.csv × the model's mass, extensor/plantarflexor positive) are outputs, compared as in
Tables 4.5–4.8. The thesis's numbers are transcribed from ../shared/reference/thesis.txt (line
numbers in THESIS). The DS model (§5.5, Table 5.1) is in `gaitlab.pipeline.thesis.normative_ds`.

    python -m gaitlab.pipeline.thesis.normative_ladder [--models model3,model5] [--moment-sd 50|none]
    python -m gaitlab.pipeline.thesis.normative_ds [50|none]
    fit_normal_model(name) -> NormalFit; fit_normal_ladder(names) -> list[NormalFit]
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import dataclass
from typing import TypedDict

import casadi as ca
import numpy as np

from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.fit import moment_basis
from gaitlab.pipeline.fit.multiple_shooting import Stage, SubPhase, grf_function, solve_stage
from gaitlab.pipeline.fit.phase_models import PhaseModel, chain_of
from gaitlab.pipeline.fit.sum_model import knee_constraints
from gaitlab.pipeline.models.description import LadderModel
from gaitlab.pipeline.models.ladder import build
from gaitlab.pipeline.thesis.normative_targets import NormalTargets, heel_rise_time_s, normal_targets

MODELS = ("model3", "model3.1", "model4", "model5")
STEP_S, N_SUB, N_NODES, PRIOR_SD_NM = 0.01, 2, 21, 5.0
MOMENT_SD_NM = 50.0  # ridge of the nodes to Winter's moments (see docs/fits.md)
# ladder segment name -> the fit's contract-like name (model3's shank tracks the tibia)
NAMES = {
    "shank_foot": "lead_tibia",
    "thigh": "lead_femur",
    "stance_foot": "lead_foot",
    "stance_tibia": "lead_tibia",
    "stance_femur": "lead_femur",
    "hat": "hat",
    "swing_femur": "trail_femur",
    "swing_tibia": "trail_tibia",
    "swing_foot": "trail_foot",
}
JOINTS = {
    "ground": None,
    "knee": "lead_knee",
    "hip": "lead_hip",
    "ankle": "lead_ankle",
    "stance_ankle": "lead_ankle",
    "stance_knee": "lead_knee",
    "stance_hip": "lead_hip",
    "swing_hip": "trail_hip",
    "swing_knee": "trail_knee",
    "swing_ankle": "trail_ankle",
}


class ThesisRms(TypedDict):
    """One model's RMS in the thesis: by segment (°), by joint (N·m), by GRF axis (%BW); the Table 4.8
    means (angles, moments, GRF)."""

    angles: dict[str, float]
    moments: dict[str, float]
    grf: dict[str, float]
    mean: tuple[float, float, float]


# thesis Tables 4.5 (thesis.txt lines 1231–1241), 4.6 (1264–1275), 4.7 (1283–1297), 4.8 (1371–1376):
# RMS in degrees / N·m / %BW
THESIS: dict[str, ThesisRms] = {
    "model3": {
        "angles": {"lead_tibia": 6.67, "lead_femur": 4.18, "hat": 0.31},
        "moments": {"lead_knee": 48.11, "lead_hip": 34.80},
        "grf": {"y": 71.91, "x": 22.89},
        "mean": (3.72, 41.46, 47.40),
    },
    "model3.1": {
        "angles": {"lead_tibia": 2.36, "lead_femur": 0.93, "hat": 0.06},
        "moments": {"lead_ankle": 23.63, "lead_knee": 26.52, "lead_hip": 24.24},
        "grf": {"y": 20.32, "x": 6.38},
        "mean": (1.12, 24.80, 13.35),
    },
    "model4": {
        "angles": {"lead_foot": 5.62, "lead_tibia": 1.84, "lead_femur": 1.64, "hat": 0.02},
        "moments": {"lead_ankle": 21.41, "lead_knee": 23.50, "lead_hip": 24.84},
        "grf": {"y": 8.91, "x": 1.28},
        "mean": (2.28, 23.25, 5.09),
    },
    "model5": {
        "angles": {
            "lead_foot": 4.65,
            "lead_tibia": 1.00,
            "lead_femur": 2.14,
            "hat": 0.02,
            "trail_foot": 0.40,
            "trail_tibia": 0.93,
            "trail_femur": 0.63,
        },
        "moments": {
            "lead_ankle": 10.06,
            "lead_knee": 5.63,
            "lead_hip": 31.16,
            "trail_ankle": 1.07,
            "trail_knee": 8.07,
            "trail_hip": 15.63,
        },
        "grf": {"y": 9.45, "x": 0.64},
        "mean": (1.40, 11.94, 5.04),
    },
}


@dataclass(frozen=True)
class NormalFit:
    """One model fitted to Winter's normal single support.

    rms_deg / rms_sd: segment -> RMS of (fit − Winter) in degrees / in SDs (Eq. 4.21);
    cost: Eq. 4.22 (Σ rms_sd); moment_rms_Nm, grf_rms_percent_bw: outputs vs Winter;
    heel_rise_s: the foot-flat → heel-rise switch (None: one phase)."""

    model: str
    rms_deg: dict
    rms_sd: dict
    cost: float
    moment_rms_Nm: dict
    grf_rms_percent_bw: dict
    heel_rise_s: float | None
    success: bool
    iterations: int
    wall_s: float
    message: str

    def mean(self) -> tuple[float, float, float]:
        """The Table 4.8 row: mean segment-angle, moment and GRF RMS."""
        return (
            float(np.mean(list(self.rms_deg.values()))),
            float(np.mean(list(self.moment_rms_Nm.values()))),
            float(np.mean(list(self.grf_rms_percent_bw.values()))),
        )


def _phase_model(model: LadderModel, first: int, tag: str) -> PhaseModel:
    """The ladder chain from link `first` on (first = 1: the foot rests on the floor) as a PhaseModel."""
    segs = model.chain.segments[first:]
    names = tuple(NAMES[s.name] for s in segs)
    joints = tuple(JOINTS[j] for j in model.joint_names[first:])
    static = sum(s.m_kg for s in model.chain.segments[:first])
    return PhaseModel(
        f"{model.name}_{tag}",
        chain_of(segs, names, model.chain.gravity_m_s2),  # the ladder's links, named as the fit's
        tuple(-o for o in model.angle_offset_rad[first:]),
        (None,) * (len(segs) + 1),
        joints,
        tuple(0.0 if j is None else 1.0 for j in joints),
        closed=False,
        hat_index=names.index("hat"),
        fixed_segments=("lead_foot",) if first else (),
        static_mass_kg=static,
    )


def _foot_geometry(model: LadderModel) -> tuple[float, tuple[float, float]]:
    """(flat angle rad, ankle position m with the MET at the origin) of a model with a stance foot."""
    flat = float(model.extras["foot_flat_rad"])
    length = model.chain.segments[0].l_m
    return flat, (-length * math.sin(flat), length * math.cos(flat))


def winter_nodes_Nm(
    model: LadderModel, joints: tuple[str, ...], node_times_s: np.ndarray, duration_s: float
) -> np.ndarray:
    """(n_nodes, n_joints) Winter's moments × the model's mass at the nodes, in the chain's sign."""
    mass = sum(s.m_kg for s in model.chain.segments)
    t = normal_targets(node_times_s, duration_s, math.degrees(model.extras.get("foot_flat_rad", 0.0)))
    return np.stack([winter_sign(j) * mass * t.moments_Nm_kg[j] for j in joints], axis=1)


def build_stage(
    model: LadderModel, time_s: np.ndarray, targets: NormalTargets, moment_sd_Nm: float | None = None
) -> tuple[Stage, float | None]:
    """The multiple-shooting stage of ladder model `model` on instants `time_s` (module docstring);
    `moment_sd_Nm`: a ridge pulling the nodes to Winter's moments (None: Eq. 4.22 alone)."""
    nodes = moment_basis.node_times(float(time_s[0]), float(time_s[-1]), N_NODES)
    subs: tuple[SubPhase, ...]
    if model.name == "model3":
        subs = (SubPhase(_phase_model(model, 0, "ss"), time_s, (0.0, 0.0)),)
        heel = None
    else:
        flat, ankle = _foot_geometry(model)
        held = {"lead_foot": flat}
        heel = heel_rise_time_s(targets) if model.name in ("model4", "model5") else None
        if heel is None:
            subs = (SubPhase(_phase_model(model, 1, "foot_flat"), time_s, ankle, fixed_angles_rad=held),)
        else:
            k = int(np.argmin(np.abs(time_s - heel)))
            subs = (
                SubPhase(_phase_model(model, 1, "foot_flat"), time_s[: k + 1], ankle, fixed_angles_rad=held),
                SubPhase(_phase_model(model, 0, "heel_rise"), time_s[k:], (0.0, 0.0)),
            )
    joints = tuple(j for j in subs[-1].model.joint_names if j)
    mass = sum(model.chain.segments[i].m_kg for i in range(model.n))
    reference = winter_nodes_Nm(model, joints, nodes, float(time_s[-1]))
    stage = Stage(
        model.name,
        subs,
        joints,
        nodes,
        PRIOR_SD_NM,
        N_SUB,
        moment_sd_Nm,
        mass * model.chain.gravity_m_s2,
        reference,
    )
    return stage, heel


def _tracked(stage: Stage, targets: NormalTargets) -> dict:
    names = {n for s in stage.subphases for n in s.model.segment_names}
    return {("segment_angles_deg", n, ""): (targets.angles_deg[n], targets.sd_deg[n]) for n in sorted(names)}


def _initial_states(stage: Stage, targets: NormalTargets) -> list[np.ndarray]:
    """States from Winter's kinematics at the shooting nodes (README: multiple shooting from data)."""
    out = []
    for sub in stage.subphases:
        idx = np.searchsorted(targets.time_s, sub.time_s - 1e-9)
        th = np.stack(
            [
                np.radians(targets.angles_deg[n][idx]) - off
                for n, off in zip(sub.model.segment_names, sub.model.angle_offset_rad, strict=True)
            ],
            axis=1,
        )
        out.append(np.concatenate([th, np.gradient(th, sub.time_s, axis=0)], axis=1))
    return out


def predicted(stage: Stage, states, nodes_Nm: np.ndarray):
    """Per tracked instant: contract angles (deg) by segment, stance GRF (%BW), moments (N·m, chain)."""
    angles: dict[str, list[np.ndarray]] = {}
    grf: list[np.ndarray] = []
    moments: list[np.ndarray] = []
    body_weight = stage.weight_N
    for j, (sub, x) in enumerate(zip(stage.subphases, states, strict=True)):
        rows = slice(0 if j == 0 else 1, None)
        t = sub.time_s[rows]
        m = moment_basis.evaluate(stage.node_times_s, nodes_Nm, t)
        f = grf_function(sub, stage.joint_names, body_weight)
        grf += [
            np.asarray(f(ca.DM(xk), ca.DM(mk)), float).ravel()[:2] for xk, mk in zip(x[rows], m, strict=True)
        ]
        moments.append(m)
        held = {n: math.degrees(v) for n, v in sub.fixed_angles_rad.items()}
        for i, (n, off) in enumerate(zip(sub.model.segment_names, sub.model.angle_offset_rad, strict=True)):
            angles.setdefault(n, []).append(np.degrees(x[rows, i] + off))
        for n, v in held.items():
            angles.setdefault(n, []).append(np.full(len(t), v))
    return {n: np.concatenate(v) for n, v in angles.items()}, np.array(grf), np.concatenate(moments)


def winter_sign(joint: str) -> float:
    """Winter's moment (hip and knee extensor +, ankle plantarflexor +) = sign · chain moment.

    On the distal segment, anticlockwise (walking to +x): a hip extensor and an ankle plantarflexor
    turn it clockwise (hip flexion = φ_femur − φ_HAT and dorsiflexion = φ_foot − φ_tibia − c fall),
    a knee extensor anticlockwise (knee flexion = φ_femur − φ_tibia falls). The stance leg's chain
    joint turns its distal link (i−1) anticlockwise, the swing leg's its distal link (i) clockwise.
    Checked against statics in tests/pipeline/thesis/test_normative_ladder.py."""
    on_distal = 1.0 if joint.endswith("knee") else -1.0
    return on_distal if joint.startswith("lead") else -on_distal


def rms(a: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(a))))


def fit_normal_model(name: str, moment_sd_Nm: float | None = MOMENT_SD_NM, max_iter: int = 200) -> NormalFit:
    """Fit ladder model `name` (MODELS) to Winter's normal single support (module docstring).

    The moment nodes start at Winter's moments (thesis §4.5.2: initial estimates from the data).
    moment_sd_Nm None: the thesis's cost (Eq. 4.22) with the smoothness prior only; a value: plus a
    ridge (node − Winter's)/moment_sd_Nm (mean square over the nodes)."""
    if name not in MODELS:
        raise GaitlabError(f"no normal-data fit for {name!r}; choose from {', '.join(MODELS)}")
    model = build(name)
    time_s = np.round(np.arange(0.0, model.duration_s + 1e-9, STEP_S), 9)
    flat = math.degrees(model.extras.get("foot_flat_rad", 0.0))
    targets = normal_targets(time_s, model.duration_s, flat)
    stage, heel = build_stage(model, time_s, targets, moment_sd_Nm)
    tracked = _tracked(stage, targets)
    nodes0 = stage.reference_nodes_Nm
    assert nodes0 is not None, "build_stage sets Winter's nodes"
    t0 = time.perf_counter()
    res = solve_stage(
        stage,
        dict(tracked),
        _initial_states(stage, targets),
        nodes0,
        max_iter=max_iter,
        extra=knee_constraints,
    )
    angles, grf, moments = predicted(stage, res.states, res.nodes_Nm)
    rms_deg, rms_sd = {}, {}
    for (_, n, _), (mean, sd) in tracked.items():
        rms_deg[n] = rms(angles[n] - mean)
        rms_sd[n] = rms((angles[n] - mean) / sd)
    mass = stage.weight_N / model.chain.gravity_m_s2
    moment_rms = {
        j: rms(winter_sign(j) * moments[:, i] - mass * targets.moments_Nm_kg[j])
        for i, j in enumerate(stage.joint_names)
    }
    grf_rms = {
        "y": rms(grf[:, 1] - targets.grf_percent_bw["y"]),
        "x": rms(grf[:, 0] - targets.grf_percent_bw["x"]),
    }
    return NormalFit(
        name,
        rms_deg,
        rms_sd,
        float(sum(rms_sd.values())),
        moment_rms,
        grf_rms,
        heel,
        res.success,
        res.iterations,
        time.perf_counter() - t0,
        res.message,
    )


def fit_normal_ladder(names=MODELS) -> list[NormalFit]:
    return [fit_normal_model(n) for n in names]


def table_row(label: str, ours: float | None, thesis: float | None) -> str:
    fmt = lambda v: "   —  " if v is None else f"{v:6.2f}"  # noqa: E731
    return f"  {label:<34}{fmt(ours)}  {fmt(thesis)}"


def format_fit(fit: NormalFit) -> list[str]:
    """Tables 4.5–4.7 for one model: ours beside the thesis's (degrees, N·m, %BW)."""
    ref = THESIS[fit.model]
    heel = "none" if fit.heel_rise_s is None else f"{fit.heel_rise_s:.2f} s"
    lines = [
        (
            f"{fit.model}: cost (Eq. 4.22) {fit.cost:.3f} SD, heel rise {heel}, IPOPT "
            f"{'converged' if fit.success else 'NOT converged (' + fit.message + ')'} in {fit.iterations} it, "
            f"{fit.wall_s:.1f} s"
        ),
        f"  {'RMS':<34}{'ours':>6}  {'thesis':>6}",
    ]
    for n, v in fit.rms_deg.items():
        lines.append(table_row(f"segment angle {n} (°) [{fit.rms_sd[n]:.2f} SD]", v, ref["angles"].get(n)))
    for j, v in fit.moment_rms_Nm.items():
        lines.append(table_row(f"moment {j} (N·m)", v, ref["moments"].get(j)))
    for axis in ("y", "x"):
        lines.append(table_row(f"GRF {axis} (%BW)", fit.grf_rms_percent_bw[axis], ref["grf"][axis]))
    return lines


def format_table_4_8(fits: list[NormalFit]) -> list[str]:
    """Table 4.8 (mean RMS per model) and Figure 4.29 (mean GRF RMS), ours / thesis."""
    lines = [
        "Table 4.8: mean RMS from Winter's means, ours / thesis (thesis.txt lines 1371-1376)",
        f"  {'model':<10}{'angles (°)':>16}{'moments (N·m)':>18}{'GRF (%BW)':>16}",
    ]
    for fit in fits:
        ours, ref = fit.mean(), THESIS[fit.model]["mean"]
        lines.append(
            f"  {fit.model:<10}" + "".join(f"{o:>9.2f} / {r:<6.2f}" for o, r in zip(ours, ref, strict=True))
        )
    lines.append(
        "Figure 4.29: mean GRF RMS (%BW) with increasing complexity: "
        + "  ".join(f"{f.model} {f.mean()[2]:.2f} (thesis {THESIS[f.model]['mean'][2]:.2f})" for f in fits)
    )
    return lines


def moment_sd_from_text(text: str) -> float | None:
    if text.strip().lower() == "none":
        return None
    try:
        value = float(text)
    except ValueError:
        value = -1.0
    if not (value > 0 and math.isfinite(value)):
        raise GaitlabError(f"--moment-sd must be a positive number of N·m or 'none' (got {text!r})")
    return value


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m gaitlab.pipeline.thesis.normative_ladder",
        description="Fit the single-support ladder to Winter's normal data "
        "and print thesis Table 4.8 beside ours",
    )
    parser.add_argument(
        "--models",
        default=",".join(MODELS),
        help="comma-separated, from "
        + ", ".join(MODELS)
        + " (the DS model, Table 5.1: python -m gaitlab.pipeline.thesis.normative_ds)",
    )
    parser.add_argument(
        "--moment-sd",
        default=str(MOMENT_SD_NM),
        help="N·m: ridge of the moment nodes to Winter's moments; 'none' = the thesis's "
        f"cost (Eq. 4.22) with the smoothness prior only (default {MOMENT_SD_NM})",
    )
    args = parser.parse_args(argv)
    try:
        sd = moment_sd_from_text(args.moment_sd)
        print(
            f"moment prior: second differences / {PRIOR_SD_NM} N·m; "
            + ("no ridge to Winter's moments" if sd is None else f"ridge (node - Winter's) / {sd} N·m")
        )
        names = [n.strip() for n in args.models.split(",") if n.strip()]
        unknown = [n for n in names if n not in MODELS]
        if unknown or not names:
            raise GaitlabError(
                f"unknown model(s) {', '.join(unknown) or '(none given)'}; choose from "
                + ", ".join(MODELS)
                + " (the DS model: python -m gaitlab.pipeline.thesis.normative_ds)"
            )
        fits = []
        for name in names:
            fits.append(fit_normal_model(name, sd))
            print("\n".join(format_fit(fits[-1])), flush=True)
        print("\n".join(format_table_4_8(fits)))
    except GaitlabError as err:
        print(f"normative_ladder: error: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
