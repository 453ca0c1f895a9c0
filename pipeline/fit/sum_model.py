"""The Sum model (thesis §5.6, §6.3.8): the double-support fit and the Model 5 single-support fit,
each on its own phase of the chosen trial, no continuity enforced between them.

Geometry from the trial: the lead foot rolls on a heel rocker fitted to the trial until it is flat
(DS Phase 1), then is held flat at its toe-off pose (angle φ_flat); in single support it rises when
its measured angle first falls 3° below φ_flat with the ankle 3 mm up (the heel-rise instant, thesis
§4.4.2), after which Model 5 pivots at the lead MET. In double support the trailing MET is held on
the floor where it is measured (closed chain, §5.2) until it rises; then the chain goes on through a
massless toe to its tip on the floor (Phase 3, §5.3.3). A trial whose legs differ may give the
trailing leg its own segments (`trail_*`, subject_fit).
Moment nodes: 6 per joint in double support, 21 in single support (§6.3.8); weak second-difference
prior (README: moments are not identifiable without one).
"""

from __future__ import annotations

import contextlib
import itertools
from dataclasses import dataclass, replace

import numpy as np

from gaitlab.pipeline.dynamics.closed_chain import close_loop, make_loop
from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.fit import moment_basis
from gaitlab.pipeline.fit import phase_models as pm
from gaitlab.pipeline.fit.multiple_shooting import Stage, StageResult, SubPhase, solve_stage
from gaitlab.pipeline.fit.targets import MOMENTS, Targets, window

JOINTS = MOMENTS  # the six joint moments of the half cycle
DS_JOINTS = JOINTS + ("trail_met",)  # + the trailing-metatarsal moment (thesis §5.3, §5.8)
HEEL_RISE_DROP_DEG = 3.0
HEEL_RISE_ANKLE_MM = 3.0
TOE_RISE_MM = 3.0
DS_NODES, SS_NODES = 6, 21
G_M_S2 = 9.81


@dataclass(frozen=True)
class FitSettings:
    prior_sd_Nm: float = 5.0
    n_sub: int | None = None  # RK4 steps per frame; None: steps of at most 10 ms
    max_iter: int = 300  # the toe-rocker DS stage needs ~150 IPOPT iterations
    ds_magnitude_sd_Nm: float = 100.0  # weak ridge on DS moments (the closed loop's null space)
    groups: tuple[str, ...] = ("joint_centres_mm", "grf_percent_bw")  # tracked channel groups
    toe_rocker: bool = True  # DS Phase 3 once the trailing MET rises (§5.3.3)
    body_weight_N: float | None = None
    # A ridge of the moment nodes of the stages named in `id_ridge_stages` towards the trial's own
    # inverse dynamics (`initial_nodes`, which has the plates' COP), SD in N·m per kg of body mass
    # (0.3: 22 N·m at 74 kg; 0.5 until 18 Dec 2026, evening: docs/fits.md); None: off. It replaces the DS ridge towards 0 (`ds_magnitude_sd_Nm`,
    # still used when the trial has no moments). In the stages of `id_prior_about_reference` the
    # second-difference prior acts on the departure from the trial's moments (docs/fits.md, measured).
    id_ridge_sd_Nm_per_kg: float | None = 0.3
    id_ridge_stages: tuple[str, ...] = ("ds", "ss")
    id_prior_about_reference: tuple[str, ...] = ("ss",)


# `gaitlab fit/study --moments`: the settings each way of treating the joint moments stands for.
# tracked (default): the pull above, so the moment RMS is partly fitted; predicted: the thesis's
# way (§4.5.3: kinematics tracked, kinetics observed), so the moment RMS is an independent check.
MOMENT_MODES: dict[str, dict[str, float | None]] = {
    "tracked": {},
    "predicted": {"id_ridge_sd_Nm_per_kg": None},
}


def with_id_ridge(stage: Stage, t: Targets, cfg: FitSettings) -> Stage:
    """`stage` with its magnitude ridge centred on the trial's inverse-dynamics nodes
    (`cfg.id_ridge_sd_Nm_per_kg` × body mass), or unchanged when that setting is None."""
    if cfg.id_ridge_sd_Nm_per_kg is None or not cfg.body_weight_N or stage.name not in cfg.id_ridge_stages:
        return stage
    if not any(np.isfinite(t.mean.get(("moments_Nm", name, ""), np.nan)).any() for name in stage.joint_names):
        return stage  # the trial has no inverse dynamics (no subject size, a foot off the plates)
    mass_kg = cfg.body_weight_N / G_M_S2
    return replace(
        stage,
        magnitude_sd_Nm=cfg.id_ridge_sd_Nm_per_kg * mass_kg,
        reference_nodes_Nm=initial_nodes(stage, t),
        prior_about_reference=stage.name in cfg.id_prior_about_reference,
    )


MAX_STEP_S = 0.010


def steps_per_frame(t: Targets, cfg: FitSettings) -> int:
    """RK4 steps per data frame: cfg.n_sub, else enough for steps of at most 10 ms (100 Hz: 1)."""
    if cfg.n_sub:
        return int(cfg.n_sub)
    return max(1, int(np.ceil(float(np.median(np.diff(t.time_s))) / MAX_STEP_S - 1e-9)))


def _pt(t: Targets, name: str, k: int) -> tuple[float, float]:
    return (
        float(t.mean[("joint_centres_mm", name, "x")][k]) / 1000.0,
        float(t.mean[("joint_centres_mm", name, "y")][k]) / 1000.0,
    )


def _angle_rad(t: Targets, name: str) -> np.ndarray:
    key = ("segment_angles_deg", name, "")
    return np.radians(t.mean[key]) if key in t.mean else np.full(len(t.time_s), np.nan)


def _nan_mean_pt(t: Targets, name: str, idx: np.ndarray) -> tuple[float, float]:
    x = np.nanmean(t.mean[("joint_centres_mm", name, "x")][idx]) / 1000.0
    y = np.nanmean(t.mean[("joint_centres_mm", name, "y")][idx]) / 1000.0
    return float(x), float(y)


def heel_rise_index(t: Targets, ss_idx: np.ndarray) -> int | None:
    """First single-support frame where the lead foot angle is 3° below its toe-off value AND the
    lead ankle is 3 mm above its toe-off height: the heel is rising. The angle alone can drift with a
    marker high on the foot (PlugInC3D.c3d: 7° over single support while its ankle stays within
    2 mm, so its foot stays flat)."""
    phi = t.mean[("segment_angles_deg", "lead_foot", "")][ss_idx]
    ankle_y = t.mean[("joint_centres_mm", "lead_ankle", "y")][ss_idx]
    below = np.flatnonzero((phi < phi[0] - HEEL_RISE_DROP_DEG) & (ankle_y > ankle_y[0] + HEEL_RISE_ANKLE_MM))
    if below.size == 0 or below[0] < 2 or below[0] > len(ss_idx) - 3:
        return None
    return int(ss_idx[below[0]])


def _sub(model, t: Targets, idx, pivot, **kw) -> SubPhase:
    return SubPhase(model, t.time_s[idx], pivot, **kw)


@dataclass(frozen=True)
class LeadFoot:
    """The lead foot's flat pose and (when the trial shows one) its heel rocker, in m / rad."""

    phi_flat: float  # contract foot angle when flat (at toe-off)
    ankle_m: tuple[float, float]  # flat-foot ankle: the pivot of DS Phase 2 and SS foot flat
    met_m: tuple[float, float]
    rocker_m: tuple[float, float] | None  # heel-rocker pivot (DS Phase 1), None when not used
    rocker_along_m: float = 0.0  # its place in the foot frame (rocker_foot)
    rocker_normal_m: float = 0.0
    flat_index: int | None = None  # frame where the foot becomes flat


FOOT_FLAT_MARGIN_DEG = 2.0
ROCKER_AHEAD_MAX_M = 0.010  # a heel rocker lies behind or under the ankle (Qualisys: 4 mm ahead)


def _rocker_fit(t: Targets, idx: np.ndarray):
    """The foot-frame point (α along ankle→MET, β normal) that moves least over frames idx."""
    ank = np.stack([t.mean[("joint_centres_mm", "lead_ankle", c)][idx] for c in "xy"], 1) / 1000.0
    met = np.stack([t.mean[("joint_centres_mm", "lead_met", c)][idx] for c in "xy"], 1) / 1000.0
    a = (met - ank) / np.linalg.norm(met - ank, axis=1, keepdims=True)
    n = np.stack([-a[:, 1], a[:, 0]], 1)
    rows = np.zeros((2 * len(idx), 4))
    rows[0::2, 0], rows[0::2, 1], rows[0::2, 2] = a[:, 0], n[:, 0], -1.0
    rows[1::2, 0], rows[1::2, 1], rows[1::2, 3] = a[:, 1], n[:, 1], -1.0
    sol, *_ = np.linalg.lstsq(rows, -ank.ravel(), rcond=None)
    if not np.all(np.isfinite(sol)) or np.linalg.cond(rows) > 1e4:
        return None
    return float(sol[0]), float(sol[1]), (float(sol[2]), float(sol[3]))


def lead_foot(t: Targets, seg: dict) -> LeadFoot:
    """Flat pose at toe-off; heel rocker fitted on the frames before foot flat (§5.3.1)."""
    idx = window(t, t.start_s, t.toe_off_s)
    phi = _angle_rad(t, "lead_foot")
    phi_flat = float(phi[idx[-1]])
    l_f = seg["foot"].l_m
    flat = np.flatnonzero(phi[idx] <= phi_flat + np.radians(FOOT_FLAT_MARGIN_DEG))
    k_flat = int(flat[0]) if flat.size else None
    fit = _rocker_fit(t, idx[: k_flat + 1]) if k_flat is not None and 2 <= k_flat <= len(idx) - 3 else None
    if fit is not None:
        along, normal, rocker = fit
        length, delta = np.hypot(along, normal), np.arctan2(normal, along)
        if 0.02 <= length <= 0.3 and along <= ROCKER_AHEAD_MAX_M:  # a heel: behind or under the ankle
            th = phi_flat + delta
            ankle = (rocker[0] - length * np.sin(th), rocker[1] + length * np.cos(th))
            met = (ankle[0] + l_f * np.sin(phi_flat), ankle[1] - l_f * np.cos(phi_flat))
            return LeadFoot(phi_flat, ankle, met, rocker, along, normal, int(idx[k_flat]))
    ankle = _pt(t, "lead_ankle", idx[-1])
    met = (ankle[0] + l_f * np.sin(phi_flat), ankle[1] - l_f * np.cos(phi_flat))
    return LeadFoot(phi_flat, ankle, met, None)


@dataclass(frozen=True)
class TrailToe:
    """The trailing toe in double support (thesis §5.3): flat and still on the floor, the chain held at
    the MET, until the MET leaves the floor (toe rise); then the foot turns over the toe's tip."""

    met_m: tuple[float, float]  # the held MET while the toe is flat
    tip_m: tuple[float, float]  # the toe tip on the floor (held in Phase 3)
    length_m: float
    flat_angle_rad: float  # contract angle of the flat toe (tip → MET axis, as the foot's)


def toe_rise_index(t: Targets, idx: np.ndarray) -> int | None:
    """First double-support frame from which the trailing MET stays more than 3 mm from where it was
    at lead contact (the MET leaves the floor); None if that leaves fewer than 3 frames of Phase 3."""
    met = np.stack([t.mean[("joint_centres_mm", "trail_met", c)][idx] for c in "xy"], axis=1)
    moved = np.linalg.norm(met - met[0], axis=1) > TOE_RISE_MM
    for k in range(1, len(idx) - 2):
        if moved[k:].all():
            return int(idx[k])
    return None


MAX_TOE_M = 0.15


def toe_length_fit_m(t: Targets, idx: np.ndarray, met_m: tuple[float, float], rise: int) -> float:
    """The toe length that best explains the trailing MET's path after toe rise as a turn about a tip
    on the floor (1-D least squares of |MET − tip| − length over the Phase 3 frames, the tip at floor
    level `length` from the held MET): the toe is fitted to the trial as the heel rocker is. Bounded to
    [MET height + 2 mm, 0.15 m]. PiG_Motion3_FF 46 mm, walk.c3d 49 mm, Qualisys 38 mm (rms 1.9–4.5 mm)."""
    post = idx[idx >= rise]
    path = np.stack([t.mean[("joint_centres_mm", "trail_met", c)][post] for c in "xy"], axis=1) / 1000.0
    path = path[np.isfinite(path).all(axis=1)]
    low = max(met_m[1], 0.0) + 0.002
    lengths = np.linspace(low, max(MAX_TOE_M, low), 300)
    tips = np.stack(
        [
            met_m[0] + np.sqrt(np.maximum(lengths**2 - met_m[1] ** 2, 0.0)),
            np.full(len(lengths), min(met_m[1], 0.0)),
        ],
        axis=1,
    )
    resid = np.linalg.norm(path[None, :, :] - tips[:, None, :], axis=2) - lengths[:, None]
    return float(lengths[int(np.argmin(np.mean(resid**2, axis=1)))])


def trail_toe(t: Targets, idx: np.ndarray, length_m: float | None, rise: int | None) -> TrailToe:
    """The flat toe: from the MET held where it is measured on average before toe rise, forward to a
    tip on the floor (y = 0 of the sagittal frame, the lab floor). `length_m` None: fitted to the MET's
    path after toe rise (`toe_length_fit_m`; 0.05 m when there is no toe rise)."""
    pre = idx if rise is None else idx[idx < rise]
    met = _nan_mean_pt(t, "trail_met", pre)  # toe rise is never the first frame
    if length_m is None:
        length_m = 0.05 if rise is None else toe_length_fit_m(t, idx, met, rise)
    drop = float(min(max(met[1], 0.0), 0.95 * length_m))
    tip = (met[0] + float(np.sqrt(length_m**2 - drop**2)), met[1] - drop)
    ux, uy = (tip[0] - met[0]) / length_m, (tip[1] - met[1]) / length_m  # chain axis u(θ) MET → tip
    theta = float(np.arctan2(-ux, uy))
    return TrailToe(met, tip, float(length_m), theta + pm.SWING_OFFSET)


def _toe_angles_rad(t: Targets, tip_m: tuple[float, float], flat_rad: float | None) -> np.ndarray:
    """(n_frames,) contract angle of the toe from the measured trailing MET to a held tip (a start
    guess), continuous in time and on the branch of the flat toe's angle at the first frame: the
    MET can turn over the tip (PiG, walk.c3d), where arctan2 would jump by 2π."""
    mx, my = (_filled(t.mean[("joint_centres_mm", "trail_met", c)] / 1000.0, t.time_s) for c in "xy")
    angle = np.unwrap(np.arctan2(-(tip_m[0] - mx), tip_m[1] - my) + pm.SWING_OFFSET)
    if flat_rad is None:
        return angle
    return angle + 2 * np.pi * np.round((flat_rad - angle[0]) / (2 * np.pi))


def ds_stage(t: Targets, seg: dict, hat_m: float, cfg: FitSettings) -> Stage:
    """DS model (§5.3). Two events split double support: the lead foot becomes flat (before it, the
    foot rolls on its heel rocker, Phase 1) and the trailing MET leaves the floor (before it, the toe is
    flat and the chain is held at the MET; after it, at the toe's tip, Phase 3). The thesis's order is
    flat → toe rise; a trial whose MET rises first gets a heel-and-toe rocker sub-phase in between."""
    idx = window(t, t.start_s, t.toe_off_s)
    if len(idx) < 3:
        raise GaitlabError("double support lasts fewer than 3 frames; the trial's events look wrong")
    foot = lead_foot(t, seg)
    flat = foot.flat_index if foot.rocker_m is not None else None
    rise = toe_rise_index(t, idx) if cfg.toe_rocker else None
    toe = trail_toe(t, idx, seg["toe"].l_m if "toe" in seg else None, rise)
    edges = sorted({int(idx[0]), int(idx[-1])} | {e for e in (flat, rise) if e is not None})
    subs = []
    for a, b in itertools.pairwise(edges):
        rocking, toe_up = flat is not None and b <= flat, rise is not None and a >= rise
        frames = idx[(idx >= a) & (idx <= b)]
        toe_len = toe.length_m if toe_up else None
        fixed_angles = {} if rocking else {"lead_foot": foot.phi_flat}
        if not toe_up:
            fixed_angles["trail_toe"] = toe.flat_angle_rad  # lying flat until toe rise
        closure = toe.tip_m if toe_up else toe.met_m
        if rocking:
            model = pm.double_support_rocker(seg, hat_m, foot.rocker_along_m, foot.rocker_normal_m, toe_len)
            subs.append(
                _sub(model, t, frames, foot.rocker_m, closure_m=closure, fixed_angles_rad=fixed_angles)
            )
        else:
            model = (
                pm.double_support_toe_rocker(seg, hat_m, toe.length_m)
                if toe_up
                else pm.double_support(seg, hat_m)
            )
            subs.append(
                _sub(
                    model,
                    t,
                    frames,
                    foot.ankle_m,
                    closure_m=closure,
                    fixed_points_m={"lead_met": foot.met_m},
                    fixed_angles_rad=fixed_angles,
                )
            )
    nodes = moment_basis.node_times(t.time_s[idx[0]], t.time_s[idx[-1]], DS_NODES)
    joints = DS_JOINTS if any(sub.model.has_toe for sub in subs) else JOINTS  # the MET moment: Phase 3 only
    stage = Stage(
        "ds",
        tuple(subs),
        joints,
        nodes,
        cfg.prior_sd_Nm,
        steps_per_frame(t, cfg),
        cfg.ds_magnitude_sd_Nm,
        cfg.body_weight_N,
    )
    return with_id_ridge(stage, t, cfg)


def ss_stage(t: Targets, seg: dict, hat_m: float, cfg: FitSettings) -> Stage:
    idx = window(t, t.toe_off_s, t.end_s)
    if len(idx) < 6:
        raise GaitlabError("single support lasts fewer than 6 frames; the trial's events look wrong")
    foot = lead_foot(t, seg)
    phi_flat, ankle, met = foot.phi_flat, foot.ankle_m, foot.met_m
    k_hr = heel_rise_index(t, idx)
    ff_model, hr_model = pm.model5_foot_flat(seg, hat_m), pm.model5_heel_rise(seg, hat_m)
    held = {"fixed_points_m": {"lead_met": met}, "fixed_angles_rad": {"lead_foot": phi_flat}}
    subs: tuple[SubPhase, ...]
    if k_hr is None:  # the foot stays flat through single support
        subs = (_sub(ff_model, t, idx, ankle, **held),)
    else:
        split = int(np.flatnonzero(idx == k_hr)[0])
        subs = (_sub(ff_model, t, idx[: split + 1], ankle, **held), _sub(hr_model, t, idx[split:], met))
    nodes = moment_basis.node_times(t.time_s[idx[0]], t.time_s[idx[-1]], SS_NODES)
    stage = Stage(
        "ss", subs, JOINTS, nodes, cfg.prior_sd_Nm, steps_per_frame(t, cfg), None, cfg.body_weight_N
    )
    return with_id_ridge(stage, t, cfg)


def _filled(values: np.ndarray, time_s: np.ndarray) -> np.ndarray:
    """Gaps interpolated in time; a channel missing altogether (e.g. no HAT CM) starts upright (0)."""
    ok = np.isfinite(values)
    if not ok.any():
        return np.zeros_like(values)
    return np.interp(time_s, time_s[ok], values[ok])


def initial_states(stage: Stage, t: Targets) -> list[np.ndarray]:
    """States from the trial's own kinematics (README: multiple shooting initialised from data)."""
    out = []
    flat_toe = next(
        (s.fixed_angles_rad["trail_toe"] for s in stage.subphases if "trail_toe" in s.fixed_angles_rad), None
    )
    for sub in stage.subphases:
        idx = np.searchsorted(t.time_s, sub.time_s - 1e-9)
        th = np.stack(
            [
                (
                    _toe_angles_rad(t, sub.held_end_m, flat_toe)
                    if name == "trail_toe"
                    else _filled(_angle_rad(t, name), t.time_s)
                )[idx]
                - off
                for name, off in zip(sub.model.segment_names, sub.model.angle_offset_rad, strict=True)
            ],
            axis=1,
        )
        om = np.gradient(th, sub.time_s, axis=0)
        if sub.model.has_toe:
            th, om = _closed_on_tip(sub, th, om)
        out.append(np.concatenate([th, om], axis=1))
    return out


def _closed_on_tip(sub, th: np.ndarray, om: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A toe sub-phase's start guess made consistent with its held tip: the trailing foot and toe
    (the thesis's dependent segments, §5.3.3) solved from the loop closure (angles and velocities) at
    every node; nodes where the measured chain cannot reach the tip keep the measured angles."""
    chain, n = sub.model.chain, sub.model.n
    end = np.asarray(sub.closure_m, float) - np.asarray(sub.pivot_m, float)
    th, om = th.copy(), om.copy()
    for k in range(len(th)):
        with contextlib.suppress(GaitlabError):  # out of reach: the measured angles stay
            th[k], om[k] = close_loop(
                chain, th[k], om[k], make_loop(chain, th[k], end_m=end, dependent=(n - 2, n - 1))
            )
    return th, om


UPRIGHT_HAT_DEG = (0.0, 5.0)  # HAT angle mean ± SD when the trial has no HAT CM (thesis §4.5.3)


def has_hat_cm(t: Targets) -> bool:
    key = ("joint_centres_mm", "hat_cm", "x")
    return key in t.mean and bool(np.isfinite(t.mean[key]).any())


def tracked_targets(stage: Stage, t: Targets, groups=("joint_centres_mm",)) -> dict:
    """Target arrays on the stage's tracked instants (shared sub-phase boundaries once). A trial
    without a HAT CM (no subject height) tracks the HAT angle at 0 ± 5° instead, the thesis's
    convention for data without a trunk (§4.5.3): else nothing holds the HAT up (the GRF can be
    met with the HAT upside down: Qualisys.c3d's fits turned it to 130°)."""
    times = np.concatenate([s.time_s if j == 0 else s.time_s[1:] for j, s in enumerate(stage.subphases)])
    idx = np.searchsorted(t.time_s, times - 1e-9)
    out = {k: (t.mean[k][idx], t.sd[k][idx]) for k in t.mean if k[0] in groups}
    if "joint_centres_mm" in groups and not has_hat_cm(t):
        mean_deg, sd_deg = UPRIGHT_HAT_DEG
        out[("segment_angles_deg", "hat", "")] = (np.full(len(idx), mean_deg), np.full(len(idx), sd_deg))
    return out


def knee_constraints(stage: Stage, xs_vars, nodes, node_accels=None):
    """No knee hyperextension, as an exact inequality (not the thesis's penalty): at every node
    knee flexion = φ_femur − φ_tibia ≥ 0 for each leg whose femur and tibia are in the chain."""
    g, lbg, ubg = [], [], []
    for sub, xv in zip(stage.subphases, xs_vars, strict=True):
        names, offs = sub.model.segment_names, sub.model.angle_offset_rad
        for side in ("lead", "trail"):
            if f"{side}_femur" in names and f"{side}_tibia" in names:
                i, j = names.index(f"{side}_femur"), names.index(f"{side}_tibia")
                g.append((xv[i, :] + offs[i] - xv[j, :] - offs[j]).T)
                lbg += [0.0] * len(sub.time_s)
                ubg += [np.inf] * len(sub.time_s)
    return g, lbg, ubg


def perturbed(x0: list[np.ndarray], start_scale: float, seed: int) -> list[np.ndarray]:
    """Start states with seeded Gaussian noise (SD start_scale × 0.05 rad on angles, × 0.5 rad/s on
    angular velocities) for a multi-start; start_scale 0: unchanged."""
    if not start_scale:
        return x0
    rng = np.random.default_rng(seed)
    return [
        x
        + rng.normal(0.0, start_scale, x.shape)
        * np.r_[np.full(x.shape[1] // 2, 0.05), np.full(x.shape[1] // 2, 0.5)]
        for x in x0
    ]


def initial_nodes(stage: Stage, t: Targets) -> np.ndarray:
    """(n_nodes, n_joints) start guess of the moment nodes (chain convention): the spline nearest the
    trial's own inverse-dynamics moments (`targets.MOMENTS`, least squares over the stage's frames);
    0 for a joint the trial has no moments for (e.g. the trailing MET). Measured 18 Dec 2026 on PiG
    against starting from 0: the same Sum optimum in 98 + 16 instead of 114 + 17 iterations; the
    Continuous fit reaches the best optimum of a 20-start run (cost 7.561 instead of 7.723)."""
    out = np.zeros((len(stage.node_times_s), len(stage.joint_names)))
    inside = (t.time_s >= stage.node_times_s[0] - 1e-9) & (t.time_s <= stage.node_times_s[-1] + 1e-9)
    for j, name in enumerate(stage.joint_names):
        values = np.asarray(t.mean.get(("moments_Nm", name, ""), np.full(len(t.time_s), np.nan)), float)
        ok = inside & np.isfinite(values)
        if ok.sum() < len(stage.node_times_s):
            continue
        sign = next(
            s.model.moment_sign[s.model.joint_names.index(name)]
            for s in stage.subphases
            if name in s.model.joint_names
        )
        out[:, j] = sign * moment_basis.fit_nodes(stage.node_times_s, t.time_s[ok], values[ok][:, None])[:, 0]
    return out


def fit_stage(
    stage: Stage,
    t: Targets,
    cfg: FitSettings,
    start_scale: float = 0.0,
    seed: int = 0,
    max_iter: int | None = None,
) -> StageResult:
    """One multiple-shooting solve; a non-zero `start_scale` perturbs the data start (multi-start);
    `max_iter` (default `cfg.max_iter`) caps IPOPT's iterations."""
    x0 = perturbed(initial_states(stage, t), start_scale, seed)
    nodes0 = initial_nodes(stage, t)
    return solve_stage(
        stage,
        tracked_targets(stage, t, cfg.groups),
        x0,
        nodes0,
        max_iter=cfg.max_iter if max_iter is None else max_iter,
        extra=knee_constraints,
    )


RETRY_MAX_ITER_WITH_FALLBACK = 100


def fit_stage_robust(
    stage: Stage, t: Targets, cfg: FitSettings, seed: int = 0, extra_starts: int = 2
) -> tuple[StageResult, list[str]]:
    """The data start first; only if IPOPT does not converge, up to `extra_starts` perturbed
    starts (seeded, so deterministic); the best objective wins. Returns (result, warnings).

    A toe-rocker stage has a fallback when it does not converge (`subject_fit`: fitted again with
    the MET held), so its perturbed starts get `RETRY_MAX_ITER_WITH_FALLBACK` iterations, not
    `cfg.max_iter`: measured 18 Dec 2026, a perturbed start that rescues a toe-rocker stage
    converges quickly (the uneven-legs test's: 38 iterations), while in the dev cohort 4 of 12
    toe-rocker DS stages cycled to max_iter from the data start and from both perturbed starts
    (900 iterations, ~60 % of the cohort's fit time) before the fallback."""
    best = fit_stage(stage, t, cfg)
    warnings = []
    has_fallback = any(sub.model.has_toe for sub in stage.subphases)
    retry_iter = min(cfg.max_iter, RETRY_MAX_ITER_WITH_FALLBACK) if has_fallback else cfg.max_iter
    for k in range(extra_starts):
        if best.success:
            break
        trial = fit_stage(stage, t, cfg, start_scale=1.0, seed=seed * 1000 + k + 1, max_iter=retry_iter)
        if (trial.success and not best.success) or trial.objective < best.objective:
            best = trial
    if not best.success:
        warnings.append(
            f"{stage.name}: the optimiser did not converge ({best.message}); the fit "
            "shown is the best found and may be poor"
        )
    return best, warnings
