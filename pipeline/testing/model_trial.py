"""A `Trial` made FROM the fit's own models, so a fit can be checked end to end (C3D →
`process_trial` → `fit_subject`) against a known answer (issue 4, recovery).

    single_support_truth(segments, hat_m, mass_kg, *, toe_off_s, end_s) -> ModelTruth
    half_cycle_truth(segments, hat_m, mass_kg, *, start_s, toe_off_s, end_s) -> (ds, ss) ModelTruth
    model_trial(ss, *, start_s, height_mm, ds=None) -> Trial
    subject_segments(height_m, mass_kg, lengths_m) -> (segments, hat_m)   the model of such a subject
    write_half_cycle_c3d(path, height_m, mass_kg, lengths_m, *, start_s, toe_off_s, end_s) -> (segments, ds, ss)

The simulations are the dynamics ENGINE's (`engine_resim.run_stage` → `gaitlab.pipeline.dynamics.simulate`,
RK4, one step per 100 Hz frame as the fit uses) of the fit's own phase models:
- single support: Model 5's foot-flat submodel (`ss_foot_flat`, thesis Table 4.3, §4.4.2), pinned at
  the lead ankle, lead foot flat at FOOT_FLAT_DEG; 21 moment nodes per joint (§6.3.8);
- double support (`half_cycle_truth`): the `ds` closed chain (§5.3.2, lead ankle → trailing MET
  held on the floor), 6 nodes; the trailing GRF (λ) falls to exactly 0 at toe-off and the SS
  simulation starts from DS's final state with the moments continuing, so the toe-off frame both
  stages track has one state, one GRF and one set of moments.
Moment nodes are LINEAR in time (so the fit's second-difference prior is exactly zero at the
truth), solved once by least squares so that the segments move near constant angular velocity
and the HAT stays upright: the trial pipeline's HAT CM is the hip raised by a constant, so an
upright HAT is the only one a trial can carry (measured: ≤ 0.001° SS alone, ≤ 0.09° half cycle).

The trial (the synthetic generator's approach, with `gaitlab.pipeline.testing.synthetic_trial`'s placement
functions): walk frame f forward, u up = the model's sagittal plane; pelvis markers place the
Harrington hips so that their mean is the model hip exactly; lateral/medial knee and ankle markers
sit ±50/±35 mm about the model's centres; MT1 is the model MET; heel and toe are rigid on each
foot. Without a DS truth the SS start pose is held still through double support. The pose is held
before the lead contact and after the trailing contact. Plates (one foot each, 300 mm long): 1
under the trailing foot until toe-off (λ in DS), 2 under the lead foot (the simulation's GRF, foot
mass included), 3 under the trailing foot after its contact. Analog samples hold each frame's value
over the frame, so every marker frame's sample is the simulation's value; the trailing plate
unloads one sample before the toe-off frame and plate 3 loads one sample after the end frame.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.optimize import least_squares

from gaitlab.pipeline.body.anthropometry import hat_cm_above_hip_mm, segment_parameters
from gaitlab.pipeline.dynamics import symbolic_chain as sc
from gaitlab.pipeline.dynamics.chain_model import Segment
from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.fit import engine_resim, moment_basis
from gaitlab.pipeline.fit import multiple_shooting as ms
from gaitlab.pipeline.fit import phase_models as pm
from gaitlab.pipeline.fit.sum_model import DS_NODES, JOINTS, SS_NODES
from gaitlab.pipeline.gait.axes import LabAxes
from gaitlab.pipeline.io.c3d_writer import write_c3d
from gaitlab.pipeline.io.trial import FileEvent, Side, SubjectParameters, Trial
from gaitlab.pipeline.testing.synthetic_trial import (
    WalkSpec,
    lab_markers,
    marker_labels,
    pelvis_markers,
    plate_record,
    walk_to_lab,
)

G_M_S2 = 9.81
# contract segment angles (deg) and angular velocities (deg/s) at the trailing toe-off
# (lead tibia, lead femur, HAT, trail femur, trail tibia, trail foot); lead foot flat at FOOT_FLAT_DEG
START_ANGLES_DEG = (8.0, 15.0, 0.0, -15.0, -40.0, -80.0)
START_RATES_DEG_S = (-90.0, -80.0, 0.0, 100.0, 120.0, 200.0)
HAT_WEIGHT = 30.0  # the HAT's weight in the design least squares (upright matters most)
FOOT_FLAT_DEG = 60.0


@dataclass(frozen=True)
class ModelTruth:
    """The known answer: one engine simulation of a fit phase model on the trial's frames."""

    stage: ms.Stage  # one sub-phase: ss_foot_flat (toe-off … end) or ds (start … toe-off)
    x0: np.ndarray  # (2n,) initial θ, ω (chain angles, rad, rad/s)
    nodes_Nm: np.ndarray  # (n_nodes, 6) moment nodes, columns JOINTS, the fit's chain convention
    states: np.ndarray  # (N+1, 2n) engine states at the frames
    grf_N: np.ndarray  # (N+1, 2) total GRF, both feet, foot mass incl. (x forward, y up)
    points_m: dict  # contract point -> (N+1, 2) walk-frame (f, u) m
    hat_angle_rad: np.ndarray  # (N+1,) contract HAT angle (≈ 0 by construction)
    segments: dict
    hat_m: float
    mass_kg: float
    grf_trail_N: np.ndarray | None = None  # (N+1, 2) GRF at the held trailing MET (double support)


def _check_mass(segments: dict, mass_kg: float) -> None:
    """The subject's mass must be the model's (both legs and the HAT), or the %BW GRF disagree."""
    total = (
        2 * (segments["foot"].m_kg + segments["tibia"].m_kg + segments["femur"].m_kg) + segments["hat"].m_kg
    )
    if abs(total - mass_kg) > 1e-6 * mass_kg:
        raise GaitlabError(
            f"the segments weigh {total:.3f} kg, not the subject's {mass_kg} kg; use "
            "gaitlab.pipeline.body.anthropometry.segment_parameters with the subject's mass"
        )


def _stage(
    segments: dict, hat_m: float, time_s: np.ndarray, ankle_m: tuple[float, float], closed: bool = False
) -> ms.Stage:
    """One sub-phase stage: Model 5 foot flat, or (closed) the `ds` chain (closure set later)."""
    model = pm.double_support(segments, hat_m) if closed else pm.model5_foot_flat(segments, hat_m)
    phi = np.radians(FOOT_FLAT_DEG)
    l_f = segments["foot"].l_m
    met = (ankle_m[0] + l_f * np.sin(phi), ankle_m[1] - l_f * np.cos(phi))
    sub = ms.SubPhase(
        model, time_s, ankle_m, fixed_points_m={"lead_met": met}, fixed_angles_rad={"lead_foot": float(phi)}
    )
    nodes_t = moment_basis.node_times(float(time_s[0]), float(time_s[-1]), DS_NODES if closed else SS_NODES)
    return ms.Stage("ss", (sub,), JOINTS, nodes_t, None, 1)


def _hold_moments(model, x0: np.ndarray) -> np.ndarray:
    """(n,) stage moment nodes (the fit's chain convention, `multiple_shooting.chain_moments`) that
    give zero angular acceleration at x0: the generalised forces Q_i = M_i − M_{i+1} cancel the
    bias (Coriolis + gravity) terms, summed from the free end."""
    n = model.n
    _, bias = sc.mass_matrix_and_bias(model.chain, list(x0[:n]), list(x0[n:]), sc.NUMPY)
    chain = np.zeros(n + 1)
    for i in range(n - 1, -1, -1):
        chain[i] = chain[i + 1] - bias[i]
    return chain[:n]


def _run(stage: ms.Stage, x0: np.ndarray, nodes: np.ndarray):
    return engine_resim.run_stage(stage, x0, nodes)[0]


def _nodes(stage: ms.Stage, p: np.ndarray) -> np.ndarray:
    """(21, 6) linear nodes from p = (offsets (6,), slopes (6,) per second)."""
    t = stage.node_times_s - stage.node_times_s[0]
    return p[None, :6] + t[:, None] * p[None, 6:]


def _design(stage: ms.Stage, x0: np.ndarray) -> np.ndarray:
    """Linear moments (offsets, slopes) whose engine simulation keeps every segment close to
    constant angular velocity from x0 and the HAT upright (least squares; starts from hold)."""
    model = stage.subphases[0].model
    n, t = model.n, stage.subphases[0].time_s - stage.subphases[0].time_s[0]
    wanted = x0[None, :n] + t[:, None] * x0[None, n:]
    weight = np.ones(n)
    weight[model.hat_index] = HAT_WEIGHT

    def residual(p):
        try:
            th = _run(stage, x0, _nodes(stage, p)).states[:, :n]
        except GaitlabError:
            return np.full(t.size * n, 1e3)
        return ((th - wanted) * weight).ravel()

    p0 = np.r_[_hold_moments(model, x0), np.zeros(n)]
    return least_squares(residual, p0, xtol=1e-12, ftol=1e-12, gtol=1e-12).x


def single_support_truth(
    segments: dict[str, Segment],
    hat_m: float,
    mass_kg: float,
    *,
    toe_off_s: float,
    end_s: float,
    rate_hz: float = 100.0,
    ankle_m: tuple[float, float] = (0.6, 0.075),
) -> ModelTruth:
    """Simulate Model 5 foot flat from the trailing toe-off to `end_s` on the frames of `rate_hz`.

    Moments: linear in time per joint, solved once (`_design`) so that the chain walks near
    constant angular velocities from START_* with the HAT upright. Segment masses must sum to `mass_kg`."""
    _check_mass(segments, mass_kg)
    k0, k1 = int(round(toe_off_s * rate_hz)), int(round(end_s * rate_hz))
    time_s = np.arange(k0, k1 + 1) / rate_hz
    stage = _stage(segments, hat_m, time_s, ankle_m)
    model = stage.subphases[0].model
    x0 = np.r_[np.radians(START_ANGLES_DEG) - np.array(model.angle_offset_rad), np.radians(START_RATES_DEG_S)]
    nodes = _nodes(stage, _design(stage, x0))
    run = _run(stage, x0, nodes)
    sub = stage.subphases[0]
    pts = [ms.point_expressions(sub, list(x[: model.n]), sc.NUMPY) for x in run.states]
    points = {name: np.array([p[name] for p in pts], float) for name in pts[0]}
    hat = run.states[:, model.hat_index] + model.angle_offset_rad[model.hat_index]
    return ModelTruth(stage, x0, nodes, run.states, run.grf_total_N, points, hat, segments, hat_m, mass_kg)


# Double support (thesis §5.3.2, the fit's `ds` stage): lead tibia, lead femur, HAT, trail femur at
# the lead contact (deg); the trailing tibia and foot close the chain on the floor point below.
DS_START_DEG = (14.0, 22.0, 0.0, -18.0)
DS_RATES_DEG_S = (-40.0, -40.0, 0.0, 40.0)
TRAIL_HEEL_RISE = 0.85  # trailing ankle height above the MET at the lead contact, × foot length
TRAIL_MET_HEIGHT_M = 0.0


def _closed_pose(model, ankle_m, phi4: np.ndarray, met_y_m: float) -> np.ndarray:
    """(6,) chain angles: the first four given (contract φ), trailing tibia and foot solved so
    that the trailing MET is on y = met_y_m behind the hip (two-circle intersection)."""
    off = np.array(model.angle_offset_rad)
    th = np.r_[phi4 - off[:4], 0.0, 0.0]
    knee = np.array(sc.joint_positions(model.chain, list(th), ankle_m, sc.NUMPY)[4], float)
    l_t, l_f = model.chain.l_m[4], model.chain.l_m[5]
    # the ankle TRAIL_HEEL_RISE·l_f above the floor line, on |A − knee| = l_t behind the knee
    a_y = met_y_m + TRAIL_HEEL_RISE * l_f
    dx = -np.sqrt(l_t**2 - (knee[1] - a_y) ** 2)
    ankle = np.array([knee[0] + dx, a_y])
    met = ankle + np.array([np.sqrt(l_f**2 - (TRAIL_HEEL_RISE * l_f) ** 2), -TRAIL_HEEL_RISE * l_f])
    for i, (p, q) in ((4, (knee, ankle)), (5, (ankle, met))):
        d = q - p  # link i runs p → q: d = l (−sin θ, cos θ)
        th[i] = np.arctan2(-d[0], d[1])
    return th


def _closed_rates(model, th: np.ndarray, om4: np.ndarray) -> np.ndarray:
    """(6,) ω: the first four given, the last two from F·ω = 0 (the held end at rest)."""
    f = np.array(sc.end_constraint_jacobian(model.chain, list(th), sc.NUMPY), float)
    last = np.linalg.solve(f[:, 4:], -f[:, :4] @ om4)
    return np.r_[om4, last]


def _ds_design(stage: ms.Stage, x0: np.ndarray, weight_N: float) -> np.ndarray:
    """Linear DS moments: lead tibia, femur, HAT, trail femur near constant velocity (HAT upright), the
    trailing GRF (λ) falling linearly from its start to exactly 0 at toe-off."""
    model = stage.subphases[0].model
    t = stage.subphases[0].time_s - stage.subphases[0].time_s[0]
    wanted = x0[None, :4] + t[:, None] * x0[None, model.n : model.n + 4]
    lam0 = np.array([0.05, 0.5]) * weight_N
    lam_wanted = lam0[None, :] * (1.0 - t / t[-1])[:, None]

    def residual(p):
        try:
            run = _run(stage, x0, _nodes(stage, p))
        except GaitlabError:
            return np.full(t.size * 6 + 2, 1e3)
        th = run.states[:, :4] - wanted
        th[:, 2] *= HAT_WEIGHT
        lam = (run.grf_trail_N - lam_wanted) / weight_N
        return np.r_[th.ravel(), lam.ravel(), 1e3 * lam[-1]]

    p0 = np.r_[_hold_moments(model, x0), np.zeros(model.n)]
    return least_squares(residual, p0, xtol=1e-12, ftol=1e-12, gtol=1e-12).x


def _ss_design_from(stage: ms.Stage, x0: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """SS slopes only (the offsets continue the DS moments), near constant velocity, HAT upright."""
    model = stage.subphases[0].model
    n, t = model.n, stage.subphases[0].time_s - stage.subphases[0].time_s[0]
    wanted = x0[None, :n] + t[:, None] * x0[None, n:]
    weight = np.ones(n)
    weight[model.hat_index] = 30.0 * HAT_WEIGHT  # slopes only: the HAT first

    def residual(slopes):
        try:
            th = _run(stage, x0, _nodes(stage, np.r_[offsets, slopes])).states[:, :n]
        except GaitlabError:
            return np.full(t.size * n, 1e3)
        return ((th - wanted) * weight).ravel()

    return np.r_[offsets, least_squares(residual, np.zeros(n), xtol=1e-12, ftol=1e-12, gtol=1e-12).x]


def _points(stage: ms.Stage, states: np.ndarray) -> dict:
    sub = stage.subphases[0]
    pts = [ms.point_expressions(sub, list(x[: sub.model.n]), sc.NUMPY) for x in states]
    return {name: np.array([p[name] for p in pts], float) for name in pts[0]}


def half_cycle_truth(
    segments: dict[str, Segment],
    hat_m: float,
    mass_kg: float,
    *,
    start_s: float,
    toe_off_s: float,
    end_s: float,
    rate_hz: float = 100.0,
    ankle_m: tuple[float, float] = (0.6, 0.075),
) -> tuple[ModelTruth, ModelTruth]:
    """(double support, single support) truths of the Sum model: the `ds` closed chain from the
    lead contact to the trailing toe-off (trailing GRF falling to exactly 0, moments linear, 6
    nodes), then Model 5 foot flat from DS's final state with the moments continuing (21 nodes).
    The shared toe-off frame is thus the same state, GRF and moments in both."""
    _check_mass(segments, mass_kg)
    if not start_s < toe_off_s < end_s:
        raise GaitlabError("the half cycle needs start_s < toe_off_s < end_s")
    weight = mass_kg * G_M_S2
    t_ds = np.arange(int(round(start_s * rate_hz)), int(round(toe_off_s * rate_hz)) + 1) / rate_hz
    t_ss = np.arange(int(round(toe_off_s * rate_hz)), int(round(end_s * rate_hz)) + 1) / rate_hz
    ds = _stage(segments, hat_m, t_ds, ankle_m, closed=True)
    model = ds.subphases[0].model
    th = _closed_pose(model, ankle_m, np.radians(DS_START_DEG), TRAIL_MET_HEIGHT_M)
    x_ds = np.r_[th, _closed_rates(model, th, np.radians(DS_RATES_DEG_S))]
    ds = _with_closure(ds, _points(ds, x_ds[None, :])["trail_met"][0])
    nodes_ds = _nodes(ds, _ds_design(ds, x_ds, weight))
    run_ds = _run(ds, x_ds, nodes_ds)
    ss = _stage(segments, hat_m, t_ss, ankle_m)
    x_ss = run_ds.states[-1].copy()
    end_moments = moment_basis.basis(ds.node_times_s, t_ds[-1:]) @ nodes_ds
    nodes_ss = _nodes(ss, _ss_design_from(ss, x_ss, end_moments[0]))
    run_ss = _run(ss, x_ss, nodes_ss)
    out = []
    for stage, x0, nodes, run in ((ds, x_ds, nodes_ds, run_ds), (ss, x_ss, nodes_ss, run_ss)):
        m = stage.subphases[0].model
        hat = run.states[:, m.hat_index] + m.angle_offset_rad[m.hat_index]
        out.append(
            ModelTruth(
                stage,
                x0,
                nodes,
                run.states,
                run.grf_total_N,
                _points(stage, run.states),
                hat,
                segments,
                hat_m,
                mass_kg,
                run.grf_trail_N,
            )
        )
    return out[0], out[1]


def subject_segments(height_m: float, mass_kg: float, lengths_m: dict) -> tuple[dict[str, Segment], float]:
    """Winter's segments (Table A.1) with the given lengths, and the hip → HAT-CM distance (m) the
    trial pipeline puts above the hip for that height: the model a trial of this subject gets."""
    return segment_parameters(height_m, mass_kg, lengths_m), hat_cm_above_hip_mm(height_m * 1000.0) / 1000.0


def write_half_cycle_c3d(
    path, height_m: float, mass_kg: float, lengths_m: dict, *, start_s: float, toe_off_s: float, end_s: float
) -> tuple[dict[str, Segment], ModelTruth, ModelTruth]:
    """`half_cycle_truth` of such a subject written as a C3D at `path`: (segments, ds, ss)."""
    segments, hat_m = subject_segments(height_m, mass_kg, lengths_m)
    ds, ss = half_cycle_truth(segments, hat_m, mass_kg, start_s=start_s, toe_off_s=toe_off_s, end_s=end_s)
    write_c3d(model_trial(ss, start_s=start_s, height_mm=height_m * 1000.0, ds=ds), path)
    return segments, ds, ss


def _with_closure(stage: ms.Stage, closure_m) -> ms.Stage:
    sub = replace(stage.subphases[0], closure_m=(float(closure_m[0]), float(closure_m[1])))
    return replace(stage, subphases=(sub,))


HEEL_MM, TOE_ALONG = (
    (-60.0, -50.0),
    1.25,
)  # heel (f, u) from the ankle with the foot at FOOT_FLAT_DEG; toe along ankle→MET
PLATE_HALF_F_MM = 150.0


def _foot_points(ankle: np.ndarray, met: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(n, 2) heel and toe rigid on a foot given its ankle and MET (n, 2) mm."""
    a = met - ankle
    turn = np.arctan2(a[:, 1], a[:, 0]) - np.arctan2(
        -np.cos(np.radians(FOOT_FLAT_DEG)), np.sin(np.radians(FOOT_FLAT_DEG))
    )
    c, s = np.cos(turn), np.sin(turn)
    heel = ankle + np.column_stack([c * HEEL_MM[0] - s * HEEL_MM[1], s * HEEL_MM[0] + c * HEEL_MM[1]])
    return heel, ankle + TOE_ALONG * a


def _frames_of(parts: list[tuple[int, ModelTruth]], n_frames: int) -> dict[str, np.ndarray]:
    """contract point -> (n_frames, 2) mm on every frame from the (first frame, truth) parts in
    time order: each part from its first frame on, the first pose held before, the last after."""
    out = {}
    for name in parts[-1][1].points_m:
        rows = np.empty((n_frames, 2))
        for f in range(n_frames):
            k, truth = next(((k, tr) for k, tr in reversed(parts) if k <= f), parts[0])
            p = np.asarray(truth.points_m[name], float)
            rows[f] = 1000.0 * (p[int(np.clip(f - k, 0, len(p) - 1))] if p.ndim == 2 else p)
        out[name] = rows
    return out


def _legs(pts: dict, lead_side: str) -> dict[str, dict[str, np.ndarray]]:
    """Walk-frame (n, 3) knee, ankle, met, heel, toe per side (r = ±const as the generator does)."""
    out = {}
    for role, side in (("lead", lead_side), ("trail", "left" if lead_side == "right" else "right")):
        sign = 1.0 if side == "right" else -1.0
        heel, toe = _foot_points(pts[f"{role}_ankle"], pts[f"{role}_met"])
        xy = {
            "knee": pts[f"{role}_knee"],
            "ankle": pts[f"{role}_ankle"],
            "met": pts[f"{role}_met"],
            "heel": heel,
            "toe": toe,
        }
        r = {"knee": 95.0, "ankle": 90.0, "met": 70.0, "heel": 85.0, "toe": 95.0}
        out[side] = {k: np.column_stack([v, np.full(len(v), sign * r[k])]) for k, v in xy.items()}
    return out


def _loads(truth: ModelTruth, ds: ModelTruth | None, n_frames: int, k: dict, ratio: int) -> dict:
    """(n_analog, 3) walk-frame GRF under the lead foot, the trailing foot before toe-off and after
    its contact. Each frame's value is held over the frame; the trailing plate unloads one analog
    sample BEFORE the toe-off frame and the contact loads one sample AFTER the end frame, so every
    single-support frame sees the simulation's GRF alone. Without a DS truth the double support is
    the SS start held still, its lead GRF the SS start's and the trailing one the rest of the weight."""
    weight = truth.mass_kg * G_M_S2
    n = n_frames * ratio
    lead, trail_off, trail_on = np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3))
    sample = np.arange(n)
    frame = sample // ratio
    lead[:, :2] = truth.grf_N[np.clip(frame - k["toe_off"], 0, len(truth.grf_N) - 1)]
    trail_off[:, :2] = np.array([0.0, weight]) - truth.grf_N[0]
    if ds is not None:
        if ds.grf_trail_N is None:
            raise ValueError("the double-support truth has no trailing GRF (half_cycle_truth sets it)")
        d = np.clip(frame - k["start"], 0, len(ds.grf_N) - 1)
        in_ds = (frame >= k["start"]) & (frame < k["toe_off"])
        lead[in_ds, :2] = (ds.grf_N - ds.grf_trail_N)[d[in_ds]]
        trail_off[in_ds, :2] = ds.grf_trail_N[d[in_ds]]
    before = sample < k["start"] * ratio
    lead[before] = 0.0
    trail_off[before] = [0.0, weight, 0.0]
    trail_off[sample >= k["toe_off"] * ratio - 1] = 0.0
    trail_on[sample > k["end"] * ratio, 1] = 0.3 * weight
    return {"lead": lead, "trail_off": trail_off, "trail_on": trail_on}


def model_trial(
    truth: ModelTruth,
    *,
    start_s: float,
    height_mm: float,
    ds: ModelTruth | None = None,
    lead_side: Side = "right",
    frames_after: int = 6,
    spec: WalkSpec | None = None,
) -> Trial:
    """The simulation as a recorded trial (module docstring): lead contact at `start_s`, trailing
    toe-off at the SS simulation's first frame, trailing contact at its last; +z up, +x forward.
    `ds`: the double-support truth (`half_cycle_truth`) from `start_s` to the toe-off; without it
    the SS start pose is held still through double support."""
    spec = spec or WalkSpec(mass_kg=truth.mass_kg, height_mm=height_mm)
    rate = 1.0 / float(np.median(np.diff(truth.stage.subphases[0].time_s)))
    ratio = int(round(spec.analog_rate_hz / rate))
    t_ss = truth.stage.subphases[0].time_s
    k = {
        "start": int(round(start_s * rate)),
        "toe_off": int(round(t_ss[0] * rate)),
        "end": int(round(t_ss[-1] * rate)),
    }
    if not 0 < k["start"] < k["toe_off"] - 2:
        raise GaitlabError("the lead contact must come at least 3 frames before the trailing toe-off")
    n_frames = k["end"] + 1 + frames_after
    t = np.arange(n_frames) / rate
    basis, to_lab = walk_to_lab(LabAxes(vertical="+z", progression="+x"), (350.0, -420.0, 0.0))
    parts = [(k["toe_off"], truth)] if ds is None else [(k["start"], ds), (k["toe_off"], truth)]
    pts = _frames_of(parts, n_frames)
    legs = _legs(pts, lead_side)
    pelvis, _ = pelvis_markers(spec, t, pts["hip"])
    labels = marker_labels("pig", "psis")
    trail: Side = "left" if lead_side == "right" else "right"
    loads = _loads(truth, ds, n_frames, k, ratio)
    plates = []
    for index, side, frame, load in (
        (1, trail, k["toe_off"], "trail_off"),
        (2, lead_side, k["toe_off"], "lead"),
        (3, trail, n_frames - 1, "trail_on"),
    ):
        foot = (legs[side]["heel"][frame] + legs[side]["met"][frame]) / 2.0
        cop = np.tile(foot * np.array([1.0, 0.0, 1.0]), (n_frames * ratio, 1))
        plates.append(plate_record(index, loads[load], cop, foot, to_lab, basis, half_f_mm=PLATE_HALF_F_MM))
    events = (
        FileEvent(lead_side, "foot_contact", float(start_s)),
        FileEvent(trail, "toe_off", float(t_ss[0])),
        FileEvent(trail, "foot_contact", float(t_ss[-1])),
    )
    return Trial(
        source_format="c3d",
        marker_rate_hz=rate,
        marker_labels=tuple(labels.values()),
        marker_descriptions=("",) * len(labels),
        markers_mm=lab_markers(pelvis, legs, labels, to_lab),
        analog_rate_hz=rate * ratio,
        plates=tuple(plates),
        events=events,
        subject=SubjectParameters(
            mass_kg=truth.mass_kg, height_mm=height_mm, leg_length_left_mm=900.0, leg_length_right_mm=900.0
        ),
    )
