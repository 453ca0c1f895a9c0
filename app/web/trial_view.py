"""The subject report's trial part: temporal-spatial header and sagittal curves over bands.

Input: processed `gaitlab.trial.v1` documents of one subject (contracts.md). The chosen trial's
normalised half cycle (0–50 % of the gait cycle, from the lead foot's contact) is drawn over the
subject's own mean ± 1 SD over all its processed walking trials and, for joint angles and GRF, over a
normal set's mean ± 1 SD (gaitlab.pipeline.normative.sets; lead limb at 0–50 % of its cycle, trailing limb at
50–100 % of its own).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from gaitlab.app.web.charts import Band, Curve, Marker, line_chart
from gaitlab.pipeline.normative.sets import NormativeSet, sagittal_joint_angles_deg

SEGMENTS = ("lead_foot", "lead_tibia", "lead_femur", "hat", "trail_femur", "trail_tibia", "trail_foot")
# The trunk (HAT) is taken as upright (gaitlab reads no trunk markers), so the "hip" here is the
# thigh against the vertical; the pelvis-relative hip flexion is in the clinical block.
JOINT_LABELS = {
    "hip_flexion_deg": ("Hip (thigh from vertical)", "flexion +, thigh against the vertical"),
    "knee_flexion_deg": ("Knee", "flexion +"),
    "ankle_dorsiflexion_deg": ("Ankle", "dorsiflexion +, 0 = shank ⟂ level sole"),
}
X_LABEL = "% gait cycle (0 = lead foot contact)"


def temporal_spatial(document: dict[str, Any]) -> dict[str, Any]:
    """Walking speed, cadence, gait-cycle and double-support times of one processed trial.

    The half cycle runs from the lead foot's contact to the trailing foot's next contact, so the gait
    cycle time is twice it (a symmetric gait), double support is start → trailing toe-off, cadence =
    2 steps per cycle, and speed = the hip's forward travel over the half cycle / its duration."""
    cycle = document.get("cycle") or {}
    if not cycle:
        return {"error": document.get("cycle_error") or "no half cycle found"}
    half_s = cycle["end_s"] - cycle["start_s"]
    out = {
        "lead_side": cycle.get("lead_side"),
        "half_cycle_s": half_s,
        "gait_cycle_s": 2 * half_s,
        "double_support_s": cycle["toe_off_s"] - cycle["start_s"],
        "single_support_s": cycle["end_s"] - cycle["toe_off_s"],
        "cadence_steps_min": 60.0 / half_s if half_s > 0 else None,
        "speed_m_s": None,
    }
    hip = ((document.get("sagittal") or {}).get("joint_centres_mm") or {}).get("hip")
    times = (document.get("sagittal") or {}).get("time_s")
    if hip and times and len(times) > 1:
        xs = np.array([p[0] if p else np.nan for p in hip], float)
        good = np.isfinite(xs)
        if good.sum() > 1:
            t = np.asarray(times, float)[good]
            out["speed_m_s"] = float((xs[good][-1] - xs[good][0]) / 1000.0 / (t[-1] - t[0]))
    return out


def _channels(normalised: dict[str, Any]) -> dict[str, np.ndarray]:
    """Flat channels (51,) of one trial: segment angles, joint angles per side, GRF per side."""
    seg = normalised["segment_angles_deg"]
    out = {f"segment:{name}": np.asarray(seg[name], float) for name in SEGMENTS if name in seg}
    for side in ("lead", "trail"):
        for channel, values in sagittal_joint_angles_deg(seg, side).items():
            out[f"joint:{side}:{channel}"] = values
        for axis in ("x", "y"):
            out[f"grf:{side}:{axis}"] = np.asarray(normalised["grf_percent_bw"][side][axis], float)
    return out


def subject_band(documents: list[dict[str, Any]]) -> dict[str, tuple[np.ndarray, np.ndarray, int]]:
    """The subject's own mean (51,), SD (51,) and trial count per channel over its processed trials."""
    stacks: dict[str, list[np.ndarray]] = {}
    for doc in documents:
        if doc.get("normalised"):
            for name, channel in _channels(doc["normalised"]).items():
                stacks.setdefault(name, []).append(channel)
    bands = {}
    for name, values in stacks.items():
        stack = np.array(values)
        sd = np.nanstd(stack, axis=0, ddof=1) if len(values) > 1 else np.full(stack.shape[1], np.nan)
        bands[name] = (np.nanmean(stack, axis=0), sd, len(values))
    return bands


def _phase_markers(document: dict[str, Any]) -> list[Marker]:
    cycle = document.get("cycle") or {}
    if not cycle:
        return []
    half = cycle["end_s"] - cycle["start_s"]
    to_percent = 50.0 * (cycle["toe_off_s"] - cycle["start_s"]) / half if half > 0 else None
    marks = [Marker(0.0, "FC lead")]
    if to_percent is not None:
        marks.append(Marker(to_percent, "TO trail"))
    return marks + [Marker(50.0, "FC trail")]


def trial_charts(
    document: dict[str, Any], documents: list[dict[str, Any]], normal: NormativeSet | None
) -> list[dict[str, Any]]:
    """Charts of one trial: [{group, id, svg}], joint angles and GRF with the normal band."""
    normalised = document.get("normalised")
    if not normalised:
        return []
    percent = np.asarray(normalised["percent"], float)
    own, bands = _channels(normalised), subject_band(documents)
    markers, charts = _phase_markers(document), []

    def chart(
        group: str, key: str, title: str, y_label: str, normal_channel: str | None = None, side: str = "lead"
    ) -> None:
        chart_bands = []
        if normal is not None and normal_channel in normal.bands:
            mean, sd = normal.bands[normal_channel].at(percent + (50.0 if side == "trail" else 0.0))
            if sd is None:
                chart_bands.append(Band(f"{normal.title}", percent, mean, mean, "normal-band"))
            else:
                chart_bands.append(
                    Band(f"{normal.title}, mean ±1 SD", percent, mean - sd, mean + sd, "normal-band")
                )
        if key in bands and bands[key][2] > 1:
            mean, sd, count = bands[key]
            chart_bands.append(Band(f"subject mean ±1 SD ({count} trials)", percent, mean - sd, mean + sd))
        curves = [Curve("this trial", percent, own[key], f"trial {side}")]
        if normal is not None and normal_channel in normal.bands and normal.bands[normal_channel].sd is None:
            curves.insert(0, Curve(normal.title, percent, chart_bands[0].low, "normal-mean"))
        chart_id = "chart-" + key.replace(":", "-").replace("_", "-")
        charts.append(
            {
                "group": group,
                "id": chart_id,
                "key": key,
                "svg": line_chart(
                    title,
                    X_LABEL,
                    y_label,
                    curves,
                    chart_bands,
                    markers,
                    x_range=(0.0, 50.0),
                    chart_id=chart_id,
                ),
            }
        )

    for channel, (joint, sign) in JOINT_LABELS.items():
        for side in ("lead", "trail"):
            chart(
                "Joint angles",
                f"joint:{side}:{channel}",
                f"{joint}, {side} limb",
                f"{joint.split(' (')[0].lower()} angle (°)\n{sign}",
                channel,
                side,
            )
    for side in ("lead", "trail"):
        chart(
            "Ground reaction force",
            f"grf:{side}:y",
            f"Vertical GRF, {side} foot",
            "vertical GRF (%BW)\non the body, up +",
            "grf_y_percent_bw",
            side,
        )
        chart(
            "Ground reaction force",
            f"grf:{side}:x",
            f"Horizontal GRF, {side} foot",
            "horizontal GRF (%BW)\non the body, forward +",
            "grf_x_percent_bw",
            side,
        )
    for name in SEGMENTS:
        if name == "hat":  # an assumption (upright), not a measurement: not drawn
            continue
        if f"segment:{name}" in own:
            chart(
                "Segment angles",
                f"segment:{name}",
                f"{name.replace('_', ' ')} angle",
                "segment angle (°)\nfrom vertical, anticlockwise +",
                side=name.split("_")[0],
            )
    return charts
