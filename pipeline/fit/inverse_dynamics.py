"""The trial's own joint moments, by inverse dynamics of the fit's chain on the measured
kinematics (the "experimental" moments the fitted ones are compared with; thesis Tables 5.1, 6.2).

For each sub-phase chain, the measured segment angles (chain convention) are smoothed with a
cubic smoothing spline (GCV, `scipy.interpolate.make_smoothing_spline`) and differentiated; the
generalised forces are Q = B(θ) θ̈ + b(θ, θ̇) (Eq. 3.13 rearranged), minus Fᵀλ for a closed chain
with λ the MEASURED trailing-foot GRF (thesis §5.2.4). Joint moments follow from the free end,
M_{n+1} = 0, M_i = M_{i+1} − Q_i. They depend on the model's anthropometry and on the data's
noise: a reference, not ground truth.
"""
from __future__ import annotations

import numpy as np
from scipy.interpolate import make_smoothing_spline

from pipeline.fit import symbolic_chain as sc
from pipeline.fit.multiple_shooting import Stage, SubPhase
from pipeline.fit.targets import Targets


def include_first(subphases, j):
    from pipeline.fit.solution import include_first as rule
    return rule(subphases, j)


def _measured_chain_angles(sub: SubPhase, t: Targets) -> np.ndarray | None:
    cols = []
    for name, off in zip(sub.model.segment_names, sub.model.angle_offset_rad):
        key = ("segment_angles_deg", name, "")
        values = t.mean.get(key)
        if name == "hat" and (values is None or not np.isfinite(values).any()):
            values = np.zeros(len(t.time_s))          # no trunk markers: the HAT upright (§4.5.3)
        if values is None or not np.isfinite(values).all():
            return None
        cols.append(np.radians(values) - off)
    return np.stack(cols, axis=1)           # (n_frames, n) on t.time_s


def subphase_moments_Nm(sub: SubPhase, t: Targets, body_weight_N: float) -> np.ndarray | None:
    """(len(sub.time_s), n) chain joint moments M_1 … M_n from the measured motion, or None."""
    theta = _measured_chain_angles(sub, t)
    if theta is None:
        return None
    p, n = sub.model.params, sub.model.n
    idx = np.searchsorted(t.time_s, sub.time_s - 1e-9)
    splines = [make_smoothing_spline(t.time_s, theta[:, i]) for i in range(n)]
    th = np.stack([s(t.time_s[idx]) for s in splines], axis=1)
    om = np.stack([s.derivative(1)(t.time_s[idx]) for s in splines], axis=1)
    al = np.stack([s.derivative(2)(t.time_s[idx]) for s in splines], axis=1)
    out = np.zeros((len(idx), n))
    for k, frame in enumerate(idx):
        b_mat, bias = sc.mass_matrix_and_bias(p, list(th[k]), list(om[k]), sc.NUMPY)
        q = np.array(b_mat) @ al[k] + np.array(bias)
        if sub.model.closed:
            lam = np.array([t.mean[("grf_percent_bw", "trail", c)][frame] for c in "xy"]) * body_weight_N / 100.0
            q = q - np.array(sc.end_constraint_jacobian(p, list(th[k]), sc.NUMPY)).T @ np.nan_to_num(lam)
        m = np.zeros(n + 1)
        for i in range(n - 1, -1, -1):
            m[i] = m[i + 1] - q[i]
        out[k] = m[:n]
    return out


def experimental_moments(stages: list[Stage], t: Targets, body_weight_N: float) -> dict:
    """Named joint moments (reporting sign) on the fit's predicted time base, {name: [N·m]}."""
    out: dict[str, list] = {}
    for stage in stages:
        for j, sub in enumerate(stage.subphases):
            mom = subphase_moments_Nm(sub, t, body_weight_N)
            first = 0 if include_first(stage.subphases, j) else 1
            for i, (name, sign) in enumerate(zip(sub.model.joint_names, sub.model.moment_sign)):
                if name and i < sub.model.n:
                    vals = [None] * (len(sub.time_s) - first) if mom is None else \
                        [float(sign * v) for v in mom[first:, i]]
                    out.setdefault(name, []).extend(vals)
    return out
