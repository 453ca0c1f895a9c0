"""Per-fit reports: RMS per channel and leg (thesis Tables A.3, A.5, 6.2), discontinuities at
TO1/FC1/TO2/FC2 for one limb followed through the cycle (Tables A.4, 5.3, 6.4), the fraction of
time within ±1 and ±2 SD (§5.7) and the Table 6.1 summary row.

All functions take the `predicted` and `experimental` blocks of a fit document (plain lists), so
a test can recompute every number from the returned trajectories.

Discontinuities of the half cycle followed as one limb (L = the lead limb): TO1 = lead channels at
toe-off (end of DS vs start of SS); TO2 = trail channels there (the limb's next toe-off is, by
symmetry, this half cycle's trailing toe-off); FC1 = lead at the end of SS vs trail at the start of
DS (the mirrored next double support); FC2 = trail at the end of SS vs lead at the start of DS.
Positions at FC are compared after shifting x by the hip's advance (one step), so only the shape
of the configuration counts; hip and HAT are shared by both limbs.

`trial_discontinuities` applies the same comparison to the trial's own (experimental) channels:
a trial is not periodic (its two ends are different steps), so its FC "jumps" are the trial's
step-to-step asymmetry, and its FC2 GRF is the load the lead foot already carries in the frame of
heel strike. A model's jump is an artefact where the trial shows none (docs/fits.md).
`mean_discontinuities` is the Table 6.3 row: the mean over events and channels of each group.
"""

from __future__ import annotations

from typing import Any

import numpy as np

EVENTS = ("TO1", "FC1", "TO2", "FC2")
LEGS = {"lead_stance": "lead", "trail_swing": "trail"}
JOINTS = ("met", "ankle", "knee")
SEGMENTS = ("foot", "tibia", "femur")


def _rms(pred, mean) -> float | None:
    p, m = np.asarray(pred, float), np.asarray(mean, float)
    ok = np.isfinite(p) & np.isfinite(m)
    return float(np.sqrt(np.mean((p[ok] - m[ok]) ** 2))) if ok.any() else None


def _jc(block, name, comp):
    pts = np.asarray(block["joint_centres_mm"][name], float)
    return pts[:, 0 if comp == "x" else 1]


def rms(predicted: dict, experimental: dict) -> dict:
    """RMS in units per channel and leg (contract `rms`)."""

    def jc(name, comp):
        e = experimental["joint_centres_mm"].get(name)
        if e is None or name not in predicted["joint_centres_mm"]:
            return None
        return _rms(_jc(predicted, name, comp), np.asarray(e["mean"], float)[:, 0 if comp == "x" else 1])

    out: dict[str, dict[str, Any]] = {
        "joint_centres_mm": {},
        "segment_angles_deg": {},
        "moments_Nm": {},
        "grf_percent_bw": {},
    }
    for j in JOINTS:
        out["joint_centres_mm"][j] = {
            leg: {c: jc(f"{side}_{j}", c) for c in "xy"} for leg, side in LEGS.items()
        }
    for shared, name in (("hip", "hip"), ("hat", "hat_cm")):
        out["joint_centres_mm"][shared] = {leg: {c: jc(name, c) for c in "xy"} for leg in LEGS}
    for s in SEGMENTS + ("hat",):
        out["segment_angles_deg"][s] = {}
        for leg, side in LEGS.items():
            name = "hat" if s == "hat" else f"{side}_{s}"
            e = experimental["segment_angles_deg"].get(name)
            out["segment_angles_deg"][s][leg] = (
                None if e is None else _rms(predicted["segment_angles_deg"][name], e["mean"])
            )
    for j in ("ankle", "knee", "hip"):
        out["moments_Nm"][j] = {}
        for leg, side in LEGS.items():
            e = experimental.get("moments_Nm", {}).get(f"{side}_{j}")
            out["moments_Nm"][j][leg] = (
                None
                if e is None
                else _rms(
                    predicted["moments_Nm"][f"{side}_{j}"], [np.nan if v is None else v for v in e["mean"]]
                )
            )
    for c in "xy":
        out["grf_percent_bw"][c] = {
            leg: _rms(predicted["grf_percent_bw"][side][c], experimental["grf_percent_bw"][side][c]["mean"])
            for leg, side in LEGS.items()
        }
    return out


def _boundaries(predicted: dict) -> tuple[int, int, int, int]:
    """Indices (DS start, DS end, SS start, SS end) in predicted's time base."""
    phase = predicted["phase"]
    ds = [i for i, p in enumerate(phase) if p.startswith("ds")]
    ss = [i for i, p in enumerate(phase) if not p.startswith("ds")]
    return ds[0], ds[-1], ss[0], ss[-1]


def _series(predicted, group, name, comp=""):
    if group == "joint_centres_mm":
        return _jc(predicted, name, comp)
    if group == "grf_percent_bw":
        return np.asarray(predicted[group][name][comp], float)
    return np.asarray(predicted[group][name], float)


def _jump(predicted, group, side_a, side_b, a_idx, b_idx, base, comp, shift):
    """|a − b − shift|; None when a channel is missing or not finite there (trial data)."""
    name_a = base if side_a is None else f"{side_a}_{base}"
    name_b = base if side_b is None else f"{side_b}_{base}"
    if name_a not in predicted[group] or name_b not in predicted[group]:
        return None
    a, b = _series(predicted, group, name_a, comp)[a_idx], _series(predicted, group, name_b, comp)[b_idx]
    jump = abs(a - b - shift)
    return float(jump) if np.isfinite(jump) else None


def discontinuities(predicted: dict) -> dict:
    """Contract `discontinuities`: four values per channel (TO1, FC1, TO2, FC2)."""
    ds0, ds1, ss0, ss1 = _boundaries(predicted)
    hip_x = _jc(predicted, "hip", "x")
    step = hip_x[ss1] - hip_x[ds0]
    pairs = {
        "TO1": ("lead", "lead", ds1, ss0, 0.0),
        "TO2": ("trail", "trail", ds1, ss0, 0.0),
        "FC1": ("lead", "trail", ss1, ds0, step),
        "FC2": ("trail", "lead", ss1, ds0, step),
    }

    def four(group, base, comp="", shared=False):
        vals = []
        for ev in EVENTS:
            sa, sb, ia, ib, shift = pairs[ev]
            shift = shift if (group == "joint_centres_mm" and comp == "x") else 0.0
            vals.append(
                _jump(
                    predicted,
                    group,
                    None if shared else sa,
                    None if shared else sb,
                    ia,
                    ib,
                    base,
                    comp,
                    shift,
                )
            )
        return vals

    out: dict[str, Any] = {
        "events": list(EVENTS),
        "joint_centres_mm": {},
        "segment_angles_deg": {},
        "moments_Nm": {},
        "grf_percent_bw": {},
    }
    for j in JOINTS:
        out["joint_centres_mm"][j] = {c: four("joint_centres_mm", j, c) for c in "xy"}
    out["joint_centres_mm"]["hip"] = {c: four("joint_centres_mm", "hip", c, True) for c in "xy"}
    out["joint_centres_mm"]["hat"] = {c: four("joint_centres_mm", "hat_cm", c, True) for c in "xy"}
    for s in SEGMENTS:
        out["segment_angles_deg"][s] = four("segment_angles_deg", s)
    out["segment_angles_deg"]["hat"] = four("segment_angles_deg", "hat", shared=True)
    for j in ("ankle", "knee", "hip"):
        out["moments_Nm"][j] = four("moments_Nm", j)
    for c in "xy":
        out["grf_percent_bw"][c] = [_jump_grf(predicted, pairs[ev], c) for ev in EVENTS]
    return out


def _jump_grf(predicted, pair, comp):
    sa, sb, ia, ib, _ = pair
    a = np.asarray(predicted["grf_percent_bw"][sa][comp], float)[ia]
    b = np.asarray(predicted["grf_percent_bw"][sb][comp], float)[ib]
    jump = abs(a - b)
    return float(jump) if np.isfinite(jump) else None


def _means(values) -> np.ndarray:
    return np.asarray([np.nan if v is None else v for v in values], float)


def trial_discontinuities(predicted: dict, experimental: dict) -> dict:
    """`discontinuities` of the trial itself: the experimental means (on predicted's time base and
    phases) compared at the same events (None where the trial lacks a channel)."""
    trial = {
        "phase": predicted["phase"],
        "joint_centres_mm": {},
        "segment_angles_deg": {},
        "moments_Nm": {},
        "grf_percent_bw": {},
    }
    for name, e in experimental["joint_centres_mm"].items():
        trial["joint_centres_mm"][name] = [
            [np.nan, np.nan] if p is None else [np.nan if v is None else v for v in p] for p in e["mean"]
        ]
    for group in ("segment_angles_deg", "moments_Nm"):
        for name, e in experimental.get(group, {}).items():
            trial[group][name] = _means(e["mean"])
    for side, comps in experimental["grf_percent_bw"].items():
        trial["grf_percent_bw"][side] = {c: _means(e["mean"]) for c, e in comps.items()}
    return discontinuities(trial)


def mean_discontinuities(disc: dict) -> dict:
    """Table 6.3 row: per group, the mean over every channel and event of a `discontinuities` block."""
    return {
        "segment_angle_deg": _mean_leaves(disc["segment_angles_deg"]),
        "joint_centre_mm": _mean_leaves(disc["joint_centres_mm"]),
        "moment_Nm": _mean_leaves(disc["moments_Nm"]),
        "grf_percent_bw": _mean_leaves(disc["grf_percent_bw"]),
    }


def within_sd_fractions(predicted: dict, experimental: dict) -> dict:
    """Fraction of instants each channel lies within ±1 SD and ±2 SD of the mean (§5.7)."""
    out = {}
    for name, e in experimental["joint_centres_mm"].items():
        for c, col in (("x", 0), ("y", 1)):
            out[f"joint_centres_mm.{name}.{c}"] = _fractions(
                _jc(predicted, name, c),
                np.asarray(e["mean"], float)[:, col],
                np.asarray(e["sd"], float)[:, col],
            )
    for name, e in experimental["segment_angles_deg"].items():
        out[f"segment_angles_deg.{name}"] = _fractions(
            predicted["segment_angles_deg"][name], e["mean"], e["sd"]
        )
    for name, e in experimental.get("moments_Nm", {}).items():
        out[f"moments_Nm.{name}"] = _fractions(
            predicted["moments_Nm"][name], [np.nan if v is None else v for v in e["mean"]], e["sd"]
        )
    for side in ("lead", "trail"):
        for c in "xy":
            e = experimental["grf_percent_bw"][side][c]
            out[f"grf_percent_bw.{side}.{c}"] = _fractions(
                predicted["grf_percent_bw"][side][c], e["mean"], e["sd"]
            )
    return out


def _fractions(pred, mean, sd) -> dict:
    p, m, s = (np.asarray(v, float) for v in (pred, mean, sd))
    ok = np.isfinite(p) & np.isfinite(m) & np.isfinite(s) & (s > 0)
    if not ok.any():
        return {"within_1sd": None, "within_2sd": None}
    z = np.abs(p[ok] - m[ok]) / s[ok]
    return {"within_1sd": float(np.mean(z <= 1.0)), "within_2sd": float(np.mean(z <= 2.0))}


def _mean_leaves(tree) -> float | None:
    vals = []

    def walk(t):
        if isinstance(t, dict):
            for v in t.values():
                walk(v)
        elif isinstance(t, list):
            for v in t:
                walk(v)
        elif t is not None:
            vals.append(float(t))

    walk(tree)
    return float(np.mean(vals)) if vals else None


def summary(rms_block: dict) -> dict:
    """Table 6.1 row: mean RMS of segment angles (HAT once), joint centres (x and y separately,
    hip and HAT once), moments, GRF."""
    jc = dict(rms_block["joint_centres_mm"])
    shared = {k: {"lead_stance": jc[k]["lead_stance"]} for k in ("hip", "hat")}
    jc.update(shared)
    ang = dict(rms_block["segment_angles_deg"])
    ang["hat"] = {"trail_swing": ang["hat"]["trail_swing"]}
    return {
        "segment_angle_deg": _mean_leaves(ang),
        "joint_centre_mm": _mean_leaves(jc),
        "moment_Nm": _mean_leaves(rms_block["moments_Nm"]),
        "grf_percent_bw": _mean_leaves(rms_block["grf_percent_bw"]),
    }
