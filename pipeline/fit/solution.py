"""A fit's `solution` block (JSON) and its exact re-simulation into `predicted`.

The solution holds everything needed to rebuild each stage (segment parameters, pivots, held
points, sub-phase times, moment nodes, initial state); `resimulate(solution, mass_kg)` runs the
engine again and returns the same `predicted` block bit for bit.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from gaitlab.pipeline.dynamics import symbolic_chain as sc
from gaitlab.pipeline.dynamics.chain_model import Segment
from gaitlab.pipeline.fit import engine_resim
from gaitlab.pipeline.fit import phase_models as pm
from gaitlab.pipeline.fit.multiple_shooting import Stage, SubPhase, angle_expressions, point_expressions
from gaitlab.pipeline.fit.sum_model import DS_JOINTS
from gaitlab.pipeline.fit.targets import JOINT_CENTRES, SEGMENTS

BUILDERS: dict[str, Callable[..., pm.PhaseModel]] = {
    "ds": pm.double_support,
    "ss_foot_flat": pm.model5_foot_flat,
    "ss_heel_rise": pm.model5_heel_rise,
    "ds_heel_rocker": pm.double_support_rocker,
    "ds_heel_toe_rocker": pm.double_support_rocker,
    "ds_toe_rocker": pm.double_support_toe_rocker,
}
# the channels `predicted` carries at every instant: the data's (a model's helper links, e.g. the trailing
# toe, are not data channels and are left out) and every fitted moment (0 where a sub-phase's model has
# no such joint)
REPORTED_POINTS, REPORTED_SEGMENTS, REPORTED_MOMENTS = JOINT_CENTRES, SEGMENTS, DS_JOINTS
G = 9.81


def stage_to_dict(
    stage: Stage,
    x0: np.ndarray,
    nodes_Nm: np.ndarray,
    segments: dict,
    hat_m: float,
    starts: list[np.ndarray] | None = None,
) -> dict:
    return {
        "subphase_initial_states": None
        if starts is None
        else [np.asarray(x, float).tolist() for x in starts],
        "name": stage.name,
        "joint_names": list(stage.joint_names),
        "node_times_s": [float(t) for t in stage.node_times_s],
        "nodes_Nm": np.asarray(nodes_Nm, float).tolist(),
        "moment_convention": "chain: joint i turns segment i-1 anticlockwise, segment i clockwise (Eq. 3.13)",
        "prior_sd_Nm": stage.prior_sd_Nm,
        "magnitude_sd_Nm": stage.magnitude_sd_Nm,
        "rk4_steps_per_frame": stage.n_sub,
        "segments": {
            k: {"m_kg": s.m_kg, "d_m": s.d_m, "e_m": s.e_m, "l_m": s.l_m, "I_kgm2": s.I_kgm2}
            for k, s in segments.items()
        },
        "hip_to_hat_cm_m": float(hat_m),
        "initial_state": {
            "theta_rad": [float(v) for v in x0[: stage.subphases[0].model.n]],
            "omega_rad_s": [float(v) for v in x0[stage.subphases[0].model.n :]],
        },
        "subphases": [
            {
                "model": s.model.name,
                "model_args": _model_args(s),
                "time_s": [float(t) for t in s.time_s],
                "pivot_m": list(map(float, s.pivot_m)),
                "closure_m": None if s.closure_m is None else list(map(float, s.closure_m)),
                "fixed_points_m": {k: list(map(float, v)) for k, v in s.fixed_points_m.items()},
                "fixed_angles_rad": {k: float(v) for k, v in s.fixed_angles_rad.items()},
            }
            for s in stage.subphases
        ],
    }


def _model_args(sub: SubPhase) -> list[float]:
    """Extra builder arguments of a sub-phase model (the heel rocker's place in the foot frame, the
    toe's length)."""
    toe = [float(sub.model.chain.l_m[-1])] if sub.model.has_toe else []
    if sub.model.name not in ("ds_heel_rocker", "ds_heel_toe_rocker"):
        return toe
    _, _, along, normal = sub.model.attached_points[0]
    length = sub.model.chain.l_m[0]
    # invert rocker_foot: the MET sits at (L − l_f cos δ, l_f sin δ) on the rocker link
    delta = float(np.arctan2(normal, length - along))
    return [float(length * np.cos(delta)), float(length * np.sin(delta))] + toe


def stage_from_dict(d: dict) -> tuple[Stage, np.ndarray, np.ndarray]:
    seg = {k: Segment(k, **v) for k, v in d["segments"].items()}
    subs = tuple(
        SubPhase(
            BUILDERS[s["model"]](seg, d["hip_to_hat_cm_m"], *s.get("model_args", [])),
            np.asarray(s["time_s"], float),
            tuple(s["pivot_m"]),
            None if s["closure_m"] is None else tuple(s["closure_m"]),
            {k: tuple(v) for k, v in s["fixed_points_m"].items()},
            dict(s["fixed_angles_rad"]),
        )
        for s in d["subphases"]
    )
    stage = Stage(
        d["name"],
        subs,
        tuple(d["joint_names"]),
        np.asarray(d["node_times_s"], float),
        d["prior_sd_Nm"],
        d["rk4_steps_per_frame"],
        d["magnitude_sd_Nm"],
    )
    x0 = np.r_[d["initial_state"]["theta_rad"], d["initial_state"]["omega_rad_s"]]
    return stage, x0, np.asarray(d["nodes_Nm"], float)


def starts_of(d: dict) -> list[np.ndarray] | None:
    starts = d.get("subphase_initial_states")
    return None if starts is None else [np.asarray(x, float) for x in starts]


def include_first(subphases, j: int) -> bool:
    """A sub-phase's first node is reported unless it merely continues the previous sub-phase of
    the same support phase; toe-off is reported twice (end of DS, start of SS) in every model."""
    return j == 0 or subphases[j - 1].model.name.startswith("ds") != subphases[j].model.name.startswith("ds")


def _frames(run, first: bool):
    start = 0 if first else 1
    sub = run.sub
    for k in range(start, len(sub.time_s)):
        yield k, sub


def predicted_block(stage_runs: list, mass_kg: float) -> dict:
    """`predicted` on the concatenated node times (toe-off appears twice: end of DS, start of SS)."""
    out = {
        "time_s": [],
        "phase": [],
        "joint_centres_mm": {},
        "segment_angles_deg": {},
        "moments_Nm": {},
        "grf_percent_bw": {"lead": {"x": [], "y": []}, "trail": {"x": [], "y": []}},
    }
    bw = mass_kg * G / 100.0
    for runs in stage_runs:
        subs = [r.sub for r in runs]
        for j, run in enumerate(runs):
            for k, sub in _frames(run, include_first(subs, j)):
                _append_frame(out, run, sub, k, bw)
    return out


def _append_frame(out, run, sub: SubPhase, k: int, bw: float) -> None:
    n = sub.model.n
    th = [float(v) for v in run.states[k, :n]]
    out["time_s"].append(float(sub.time_s[k]))
    out["phase"].append(sub.model.name)
    points = point_expressions(sub, th, sc.NUMPY)
    for name in REPORTED_POINTS:
        if name in points:
            x, y = points[name]
            out["joint_centres_mm"].setdefault(name, []).append([1000.0 * float(x), 1000.0 * float(y)])
    angles = angle_expressions(sub, th)
    for name in REPORTED_SEGMENTS:
        if name in angles:
            out["segment_angles_deg"].setdefault(name, []).append(float(np.degrees(angles[name])))
    moments = {
        jn: float(sign * run.moments_Nm[k, i])
        for i, (jn, sign) in enumerate(zip(sub.model.joint_names, sub.model.moment_sign, strict=True))
        if jn
    }
    for name in REPORTED_MOMENTS:
        out["moments_Nm"].setdefault(name, []).append(moments.get(name, 0.0))
    total = run.grf_total_N[k]
    trail = np.zeros(2) if run.grf_trail_N is None else run.grf_trail_N[k]
    for side, f in (("lead", total - trail), ("trail", trail)):
        out["grf_percent_bw"][side]["x"].append(float(f[0] / bw))
        out["grf_percent_bw"][side]["y"].append(float(f[1] / bw))


def resimulate(solution: dict, mass_kg: float) -> dict:
    """`predicted` again from a stored `solution` (engine re-simulation of every stage)."""
    runs = []
    for d in solution["stages"]:
        stage, x0, nodes = stage_from_dict(d)
        runs.append(engine_resim.run_stage(stage, x0, nodes, starts_of(d)))
    return predicted_block(runs, mass_kg)
