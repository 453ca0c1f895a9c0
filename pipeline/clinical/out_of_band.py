"""Where a clinical curve leaves the normal band: % of the cycle outside, and where.

    out_of_band(clinical, normal, n_sd=1.0) -> dict (JSON-ready, below)
    joint_summaries(result) -> {joint: one line}

The band is the normal set's mean ± `n_sd` SD (Polygon's grey band is ±1 SD) at each 1 % point
(`NormativeBand.at`, linear between the set's samples). A cycle is periodic, so the 101st point
(100 %) is the next cycle's 0 % and is not counted: "% outside" is the number of the points
0 … 99 % whose mean curve lies outside the band. A set without SD for a channel (Winter's means
only) gives `comparable: false` with the reason; a channel the set lacks is left out.

    {"normal_set": key, "title": …, "n_sd": 1.0,
     "sides": {"left": {channel: {"comparable": true, "percent_outside": 23.0,
                                  "spans": [{"from": 60, "to": 74, "where": "below"}, …],
                                  "outside": [bool × 101]}, …}, "right": …},
     "notes": [...]}
"""

from __future__ import annotations

from typing import Any

import numpy as np

from gaitlab.pipeline.documents.clinical import ClinicalDoc
from gaitlab.pipeline.normative.sets import NormativeSet

JOINTS = {
    "pelvis": ("pelvis_tilt_deg",),
    "hip": ("hip_flexion_deg", "hip_extensor_moment_Nm_kg", "hip_power_W_kg"),
    "knee": ("knee_flexion_deg", "knee_extensor_moment_Nm_kg", "knee_power_W_kg"),
    "ankle": ("ankle_dorsiflexion_deg", "ankle_plantarflexor_moment_Nm_kg", "ankle_power_W_kg"),
}
KIND = {"deg": "angle", "Nm_kg": "moment", "W_kg": "power"}


def channel_out_of_band(
    percent: np.ndarray, mean: np.ndarray, normal_mean: np.ndarray, normal_sd: np.ndarray, n_sd: float = 1.0
) -> dict[str, Any]:
    """{percent_outside, spans, outside} of one curve against one band (module docstring)."""
    low, high = normal_mean - n_sd * normal_sd, normal_mean + n_sd * normal_sd
    known = np.isfinite(mean)
    where = np.where(~known, "", np.where(mean > high, "above", np.where(mean < low, "below", "")))
    counted = known[:-1]
    outside = where != ""
    percent_outside = 100.0 * float(outside[:-1].sum()) / max(int(counted.sum()), 1)
    spans, start = [], None
    for i, label in enumerate(where):
        if start is not None and label != where[start]:
            spans.append(
                {"from": float(percent[start]), "to": float(percent[i - 1]), "where": str(where[start])}
            )
            start = None
        if start is None and label:
            start = i
    if start is not None:
        spans.append({"from": float(percent[start]), "to": float(percent[-1]), "where": str(where[start])})
    return {
        "comparable": True,
        "percent_outside": round(percent_outside, 1),
        "spans": spans,
        "outside": outside.tolist(),
        "points_known": int(counted.sum()),
    }


def out_of_band(clinical: ClinicalDoc, normal: NormativeSet, n_sd: float = 1.0) -> dict[str, Any]:
    """Every channel of both sides against `normal` (module docstring)."""
    percent = np.asarray(clinical.percent, dtype=float)
    sides: dict[str, dict[str, Any]] = {}
    for side, summary in clinical.sides.items():
        sides[side] = {}
        for channel, curve in summary.curves.items():
            if channel not in normal.bands:
                continue
            band_mean, band_sd = normal.bands[channel].at(percent)
            if band_sd is None:
                sides[side][channel] = {"comparable": False, "reason": f"{normal.title}: means only, no SD"}
                continue
            mean = np.array([np.nan if v is None else v for v in curve.mean], dtype=float)
            sides[side][channel] = channel_out_of_band(percent, mean, band_mean, band_sd, n_sd)
    return {
        "normal_set": normal.key,
        "title": normal.title,
        "n_sd": n_sd,
        "sides": sides,
        "notes": list(normal.notes),
    }


def joint_summaries(result: dict[str, Any]) -> dict[str, str]:
    """{joint: "Knee: angle L 23 % (60–74 % below), R 5 %; moment …"} for the report's top lines."""
    lines = {}
    for joint, channels in JOINTS.items():
        parts = []
        for channel in channels:
            per_side = []
            for side in ("left", "right"):
                found = result["sides"].get(side, {}).get(channel)
                if found and found.get("comparable"):
                    per_side.append(f"{side[0].upper()} {found['percent_outside']:.0f} %{_widest(found)}")
            if per_side:
                parts.append(f"{_kind(channel)} " + ", ".join(per_side))
        if parts:
            lines[joint] = f"{joint.capitalize()} — % of the cycle outside the band: " + "; ".join(parts)
    return lines


def _kind(channel: str) -> str:
    return next(kind for suffix, kind in KIND.items() if channel.endswith(suffix))


def _widest(found: dict[str, Any]) -> str:
    spans = found.get("spans") or []
    if not spans:
        return ""
    widest = max(spans, key=lambda s: s["to"] - s["from"])
    return f" ({widest['from']:.0f}–{widest['to']:.0f} % {widest['where']})"
