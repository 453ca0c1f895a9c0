"""The Sum model (thesis §5.6, §6.3.8): the double-support fit and the Model 5 single-support fit,
each on its own phase of the chosen trial, no continuity enforced between them.

Geometry from the trial: the lead foot is held flat from its pose at toe-off (angle φ_flat, ankle
pivot at its measured position); in single support it rises when its measured angle first falls
3° below φ_flat (the heel-rise instant, thesis §4.4.2), after which Model 5 pivots at the lead MET.
In double support the trailing MET is held where it is measured on average (closed chain, §5.2).
Moment nodes: 6 per joint in double support, 21 in single support (§6.3.8); weak second-difference
prior (README: moments are not identifiable without one).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.errors import GaitlabError
from pipeline.fit import moment_basis
from pipeline.fit import phase_models as pm
from pipeline.fit.multiple_shooting import Stage, StageResult, SubPhase, solve_stage
from pipeline.fit.targets import Targets, window

JOINTS = ("lead_ankle", "lead_knee", "lead_hip", "trail_hip", "trail_knee", "trail_ankle")
HEEL_RISE_DROP_DEG = 3.0
DS_NODES, SS_NODES = 6, 21


@dataclass(frozen=True)
class FitSettings:
    prior_sd_Nm: float = 5.0
    n_sub: int = 2
    max_iter: int = 100
    ds_magnitude_sd_Nm: float = 100.0   # weak ridge on DS moments (the closed loop's null space)
    groups: tuple[str, ...] = ("joint_centres_mm", "grf_percent_bw")   # tracked channel groups
    body_weight_N: float | None = None


def _pt(t: Targets, name: str, k: int) -> tuple[float, float]:
    return (float(t.mean[("joint_centres_mm", name, "x")][k]) / 1000.0,
            float(t.mean[("joint_centres_mm", name, "y")][k]) / 1000.0)


def _angle_rad(t: Targets, name: str) -> np.ndarray:
    key = ("segment_angles_deg", name, "")
    return np.radians(t.mean[key]) if key in t.mean else np.full(len(t.time_s), np.nan)


def _nan_mean_pt(t: Targets, name: str, idx: np.ndarray) -> tuple[float, float]:
    x = np.nanmean(t.mean[("joint_centres_mm", name, "x")][idx]) / 1000.0
    y = np.nanmean(t.mean[("joint_centres_mm", name, "y")][idx]) / 1000.0
    return float(x), float(y)


def heel_rise_index(t: Targets, ss_idx: np.ndarray) -> int | None:
    """First single-support frame where the lead foot angle is 3° below its toe-off value."""
    phi = t.mean[("segment_angles_deg", "lead_foot", "")][ss_idx]
    below = np.flatnonzero(phi < phi[0] - HEEL_RISE_DROP_DEG)
    if below.size == 0 or below[0] < 2 or below[0] > len(ss_idx) - 3:
        return None
    return int(ss_idx[below[0]])


def _sub(model, t: Targets, idx, pivot, **kw) -> SubPhase:
    return SubPhase(model, t.time_s[idx], pivot, **kw)


def ds_stage(t: Targets, seg: dict, hat_m: float, cfg: FitSettings) -> Stage:
    idx = window(t, t.start_s, t.toe_off_s)
    if len(idx) < 3:
        raise GaitlabError("double support lasts fewer than 3 frames; the trial's events look wrong")
    k_to = idx[-1]
    phi_flat = float(_angle_rad(t, "lead_foot")[k_to])
    ankle = _pt(t, "lead_ankle", k_to)
    met = (ankle[0] + seg["foot"].l_m * np.sin(phi_flat), ankle[1] - seg["foot"].l_m * np.cos(phi_flat))
    sub = _sub(pm.double_support(seg, hat_m), t, idx, ankle, closure_m=_nan_mean_pt(t, "trail_met", idx),
               fixed_points_m={"lead_met": met}, fixed_angles_rad={"lead_foot": phi_flat})
    nodes = moment_basis.node_times(t.time_s[idx[0]], t.time_s[idx[-1]], DS_NODES)
    return Stage("ds", (sub,), JOINTS, nodes, cfg.prior_sd_Nm, cfg.n_sub, cfg.ds_magnitude_sd_Nm,
                 cfg.body_weight_N)


def ss_stage(t: Targets, seg: dict, hat_m: float, cfg: FitSettings) -> Stage:
    idx = window(t, t.toe_off_s, t.end_s)
    if len(idx) < 6:
        raise GaitlabError("single support lasts fewer than 6 frames; the trial's events look wrong")
    k0 = idx[0]
    phi_flat = float(_angle_rad(t, "lead_foot")[k0])
    ankle = _pt(t, "lead_ankle", k0)
    met = (ankle[0] + seg["foot"].l_m * np.sin(phi_flat), ankle[1] - seg["foot"].l_m * np.cos(phi_flat))
    k_hr = heel_rise_index(t, idx)
    ff_model, hr_model = pm.model5_foot_flat(seg, hat_m), pm.model5_heel_rise(seg, hat_m)
    held = dict(fixed_points_m={"lead_met": met}, fixed_angles_rad={"lead_foot": phi_flat})
    if k_hr is None:
        subs = (_sub(hr_model, t, idx, met),)
    else:
        split = int(np.flatnonzero(idx == k_hr)[0])
        subs = (_sub(ff_model, t, idx[: split + 1], ankle, **held), _sub(hr_model, t, idx[split:], met))
    nodes = moment_basis.node_times(t.time_s[idx[0]], t.time_s[idx[-1]], SS_NODES)
    return Stage("ss", subs, JOINTS, nodes, cfg.prior_sd_Nm, cfg.n_sub, None, cfg.body_weight_N)


def _filled(values: np.ndarray, time_s: np.ndarray) -> np.ndarray:
    """Gaps interpolated in time; a channel missing altogether (e.g. no HAT CM) starts upright (0)."""
    ok = np.isfinite(values)
    if not ok.any():
        return np.zeros_like(values)
    return np.interp(time_s, time_s[ok], values[ok])


def initial_states(stage: Stage, t: Targets) -> list[np.ndarray]:
    """States from the trial's own kinematics (README: multiple shooting initialised from data)."""
    out = []
    for sub in stage.subphases:
        idx = np.searchsorted(t.time_s, sub.time_s - 1e-9)
        th = np.stack([_filled(_angle_rad(t, name), t.time_s)[idx] - off for name, off in
                       zip(sub.model.segment_names, sub.model.angle_offset_rad)], axis=1)
        om = np.gradient(th, sub.time_s, axis=0)
        out.append(np.concatenate([th, om], axis=1))
    return out


def tracked_targets(stage: Stage, t: Targets, groups=("joint_centres_mm",)) -> dict:
    """Target arrays on the stage's tracked instants (shared sub-phase boundaries once)."""
    times = np.concatenate([s.time_s if j == 0 else s.time_s[1:] for j, s in enumerate(stage.subphases)])
    idx = np.searchsorted(t.time_s, times - 1e-9)
    return {k: (t.mean[k][idx], t.sd[k][idx]) for k in t.mean if k[0] in groups}


def fit_stage(stage: Stage, t: Targets, cfg: FitSettings, start_scale: float = 0.0,
              seed: int = 0) -> StageResult:
    """One multiple-shooting solve; a non-zero `start_scale` perturbs the data start (multi-start)."""
    x0 = initial_states(stage, t)
    if start_scale:
        rng = np.random.default_rng(seed)
        x0 = [x + rng.normal(0.0, start_scale, x.shape) * np.r_[np.full(x.shape[1] // 2, 0.05),
                                                                  np.full(x.shape[1] // 2, 0.5)]
              for x in x0]
    nodes0 = np.zeros((len(stage.node_times_s), len(stage.joint_names)))
    return solve_stage(stage, tracked_targets(stage, t, cfg.groups), x0, nodes0, max_iter=cfg.max_iter)


def fit_stage_robust(stage: Stage, t: Targets, cfg: FitSettings, seed: int = 0,
                     extra_starts: int = 2) -> tuple[StageResult, list[str]]:
    """The data start first; only if IPOPT does not converge, up to `extra_starts` perturbed
    starts (seeded, so deterministic); the best objective wins. Returns (result, warnings)."""
    best = fit_stage(stage, t, cfg)
    warnings = []
    for k in range(extra_starts):
        if best.success:
            break
        trial = fit_stage(stage, t, cfg, start_scale=1.0, seed=seed * 1000 + k + 1)
        if (trial.success and not best.success) or trial.objective < best.objective:
            best = trial
    if not best.success:
        warnings.append(f"{stage.name}: the optimiser did not converge ({best.message}); the fit "
                        "shown is the best found and may be poor")
    return best, warnings
