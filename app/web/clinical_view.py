"""The report's clinical summary: a visit's gait cycles per side against the normal band, and two
visits overlaid with their differences tabulated (issue 14, items 2, 3 and 5).

Input: the `clinical` block of the visit's processed trial documents, pooled with
`gaitlab.pipeline.clinical.curves.pool_clinical` (mean ± SD over every cycle of the visit, per side);
out-of-band from `gaitlab.pipeline.clinical.out_of_band`. Left is red, right is green everywhere.

    visit_summary(documents, normal)           → {clinical, charts, oob_rows, joint_lines, st_rows, warnings}
    comparison(first, second, normal, names)   → {charts, diff_rows, st_rows}
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import numpy as np

from gaitlab.app.web.charts import Band, Curve, Marker, line_chart
from gaitlab.pipeline.clinical.curves import pool_clinical
from gaitlab.pipeline.clinical.out_of_band import joint_summaries, out_of_band
from gaitlab.pipeline.clinical.spatio_temporal import SPATIO_TEMPORAL
from gaitlab.pipeline.documents.clinical import CHANNELS, ClinicalDoc
from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.normative.sets import NormativeSet

SIDES = ("left", "right")
X_LABEL = "% gait cycle (0 and 100 = foot contact)"
TITLES = {
    "pelvis_tilt_deg": ("Pelvis tilt", "pelvis tilt (°)\nanterior +"),
    "hip_flexion_deg": ("Hip flexion", "hip angle (°)\nthigh to pelvis, flexion +"),
    "knee_flexion_deg": ("Knee flexion", "knee angle (°)\nflexion +"),
    "ankle_dorsiflexion_deg": ("Ankle dorsiflexion", "ankle angle (°)\ndorsiflexion +"),
    "hip_extensor_moment_Nm_kg": ("Hip moment", "hip moment (N·m/kg)\ninternal, extensor +"),
    "knee_extensor_moment_Nm_kg": ("Knee moment", "knee moment (N·m/kg)\ninternal, extensor +"),
    "ankle_plantarflexor_moment_Nm_kg": ("Ankle moment", "ankle moment (N·m/kg)\ninternal, plantarflexor +"),
    "hip_power_W_kg": ("Hip power", "hip power (W/kg)\ngeneration +"),
    "knee_power_W_kg": ("Knee power", "knee power (W/kg)\ngeneration +"),
    "ankle_power_W_kg": ("Ankle power", "ankle power (W/kg)\ngeneration +"),
}
GROUPS = (
    ("Joint angles", ("pelvis_tilt_deg", "hip_flexion_deg", "knee_flexion_deg", "ankle_dorsiflexion_deg")),
    (
        "Joint moments",
        ("hip_extensor_moment_Nm_kg", "knee_extensor_moment_Nm_kg", "ankle_plantarflexor_moment_Nm_kg"),
    ),
    ("Joint powers", ("hip_power_W_kg", "knee_power_W_kg", "ankle_power_W_kg")),
)
ST_LABELS = {
    "cadence_steps_min": "Cadence (steps/min)",
    "speed_m_s": "Walking speed (m/s)",
    "stride_time_s": "Stride time (s)",
    "step_time_s": "Step time (s)",
    "stride_length_m": "Stride length (m)",
    "step_length_m": "Step length (m)",
    "stance_percent": "Stance (% cycle)",
    "swing_percent": "Swing (% cycle)",
    "opposite_foot_off_percent": "Opposite foot off (% cycle)",
    "opposite_foot_contact_percent": "Opposite foot contact (% cycle)",
    "single_support_percent": "Single support (% cycle)",
    "double_support_percent": "Double support (% cycle)",
}


def pooled(documents: list[dict[str, Any]]) -> ClinicalDoc | None:
    """The visit's cycles pooled (None when no trial has clinical curves)."""
    try:
        return pool_clinical(documents)
    except GaitlabError:
        return None


def _array(values: Iterable[float | None]) -> np.ndarray:
    return np.array([np.nan if v is None else v for v in values], dtype=float)


def _mean_sd(
    clinical: ClinicalDoc, side: str, channel: str
) -> tuple[np.ndarray, np.ndarray | None, int] | None:
    curve = clinical.sides[side].curves.get(channel) if side in clinical.sides else None
    if curve is None:
        return None
    return _array(curve.mean), None if curve.sd is None else _array(curve.sd), curve.n_cycles


def _drawn(
    clinical: ClinicalDoc, side: str, channel: str, percent: np.ndarray, label: str, css: str
) -> tuple[list[Band], Curve] | None:
    """A side's mean curve (labelled `label` + its cycle count) and its ±1 SD band (if it has one)."""
    found = _mean_sd(clinical, side, channel)
    if found is None:
        return None
    mean, sd, n = found
    bands = [] if sd is None else [Band(f"{label} ±1 SD", percent, mean - sd, mean + sd, f"{side}-band{css}")]
    return bands, Curve(f"{label} ({n} cycle{'s' if n != 1 else ''})", percent, mean, f"{side}{css}")


def _normal_band(normal: NormativeSet | None, channel: str, percent: np.ndarray) -> list[Band]:
    if normal is None or channel not in normal.bands:
        return []
    mean, sd = normal.bands[channel].at(percent)
    if sd is None:
        return [Band(f"{normal.title} (mean only)", percent, mean, mean, "normal-band")]
    return [Band(f"normal: {normal.title}, mean ±1 SD", percent, mean - sd, mean + sd, "normal-band")]


def _foot_off_markers(clinical: ClinicalDoc) -> list[Marker]:
    marks = []
    for side in SIDES:
        stat = clinical.sides[side].spatio_temporal.get("stance_percent") if side in clinical.sides else None
        if stat is not None and stat.mean is not None:
            marks.append(Marker(float(stat.mean), f"FO {side[0].upper()}"))
    return marks


def _outside_curve(
    percent: np.ndarray, mean: np.ndarray, oob: dict[str, Any] | None, side: str
) -> list[Curve]:
    """The out-of-band stretches of a mean curve, drawn as a wide translucent stroke under it."""
    if not oob or not oob.get("comparable") or not any(oob.get("outside") or []):
        return []
    mask = np.array(oob["outside"], dtype=bool)
    y = np.where(mask, mean, np.nan)
    return [
        Curve(
            f"{side}: outside the normal band ({oob['percent_outside']:.0f} % of the cycle)",
            percent,
            y,
            f"outside {side}",
        )
    ]


def _chart(
    title: str,
    y_label: str,
    curves: list[Curve],
    bands: list[Band],
    markers: list[Marker],
    chart_id: str,
) -> str:
    return line_chart(
        title, X_LABEL, y_label, curves, bands, markers, x_range=(0.0, 100.0), chart_id=chart_id
    )


def visit_charts(
    clinical: ClinicalDoc, normal: NormativeSet | None, oob: dict[str, Any] | None
) -> list[dict[str, Any]]:
    """One chart per channel: left (red) and right (green) mean ± SD over the normal band, the
    out-of-band stretches shaded."""
    percent = _array(clinical.percent)
    markers, charts = _foot_off_markers(clinical), []
    for group, names in GROUPS:
        for channel in names:
            title, y_label = TITLES[channel]
            curves, bands = [], _normal_band(normal, channel, percent)
            for side in SIDES:
                drawn = _drawn(clinical, side, channel, percent, f"{side} mean", "")
                if drawn is None:
                    continue
                bands += drawn[0]
                curves += _outside_curve(
                    percent, drawn[1].y, ((oob or {}).get("sides") or {}).get(side, {}).get(channel), side
                )
                curves.append(drawn[1])
            if not any(c.css in SIDES for c in curves):
                continue
            chart_id = "clinical-" + channel.replace("_", "-")
            charts.append(
                {
                    "group": group,
                    "id": chart_id,
                    "svg": _chart(title, y_label, curves, bands, markers, chart_id),
                }
            )
    return charts


def oob_rows(oob: dict[str, Any] | None) -> list[dict[str, Any]]:
    """Per channel: % of the cycle outside the band on each side (None: not comparable/absent)."""
    rows = []
    sides = (oob or {}).get("sides") or {}
    for _, names in GROUPS:
        for channel in names:
            cells = {}
            for side in SIDES:
                entry = (sides.get(side) or {}).get(channel)
                cells[side] = entry.get("percent_outside") if entry and entry.get("comparable") else None
                cells[f"{side}_spans"] = ", ".join(
                    f"{s['from']:.0f}–{s['to']:.0f} % {s['where']}" for s in (entry or {}).get("spans") or []
                )
            if any(cells[s] is not None for s in SIDES):
                rows.append({"channel": channel, "title": TITLES[channel][0], **cells})
    return rows


def st_rows(clinical: ClinicalDoc) -> list[dict[str, Any]]:
    rows = []
    for name in SPATIO_TEMPORAL:
        cells = {
            side: clinical.sides[side].spatio_temporal.get(name) if side in clinical.sides else None
            for side in SIDES
        }
        rows.append(
            {
                "name": name,
                "label": ST_LABELS.get(name, name.replace("_", " ")),
                **{side: (None if cell is None else cell.model_dump()) for side, cell in cells.items()},
            }
        )
    return rows


def visit_summary(documents: list[dict[str, Any]], normal: NormativeSet | None) -> dict[str, Any] | None:
    clinical = pooled(documents)
    if clinical is None:
        return None
    oob = out_of_band(clinical, normal) if normal is not None else None
    return {
        "clinical": clinical,
        "charts": visit_charts(clinical, normal, oob),
        "oob": oob_rows(oob),
        "joint_lines": joint_summaries(oob) if oob else {},
        "st_rows": st_rows(clinical),
        "n_cycles": {side: clinical.sides[side].n_cycles for side in SIDES if side in clinical.sides},
        "n_trials": clinical.n_trials,
        "warnings": clinical.warnings,
        "trunk": clinical.trunk,
        "channels": CHANNELS,
    }


def _difference(first: ClinicalDoc, second: ClinicalDoc, side: str, channel: str) -> dict[str, Any] | None:
    a, b = _mean_sd(first, side, channel), _mean_sd(second, side, channel)
    if a is None or b is None:
        return None
    diff = b[0] - a[0]
    if not np.isfinite(diff).any():
        return None
    where = int(np.nanargmax(np.abs(diff)))
    return {
        "mean_diff": float(np.nanmean(diff)),
        "max_abs_diff": float(np.abs(diff[where])),
        "max_signed": float(diff[where]),
        "at_percent": float(_array(first.percent)[where]),
        "range_first": float(np.nanmax(a[0]) - np.nanmin(a[0])),
        "range_second": float(np.nanmax(b[0]) - np.nanmin(b[0])),
    }


def comparison(
    first: ClinicalDoc, second: ClinicalDoc, normal: NormativeSet | None, names: tuple[str, str]
) -> dict[str, Any]:
    """Two visits overlaid per side (first: solid, second: dashed; each its own mean ± SD) and
    the differences (second − first) per channel and side, plus the spatio-temporal table's."""
    percent = _array(first.percent)
    charts, diff_rows = [], []
    for group, channels in GROUPS:
        for channel in channels:
            title, y_label = TITLES[channel]
            for side in SIDES:
                curves, bands = [], _normal_band(normal, channel, percent)
                for clinical, name, style in ((first, names[0], ""), (second, names[1], " second")):
                    drawn = _drawn(clinical, side, channel, percent, name, style)
                    if drawn is not None:
                        bands += drawn[0]
                        curves.append(drawn[1])
                if len(curves) < 2:
                    continue
                chart_id = f"compare-{side}-" + channel.replace("_", "-")
                charts.append(
                    {
                        "group": f"{group}, {side}",
                        "id": chart_id,
                        "svg": _chart(f"{title}, {side}", y_label, curves, bands, [], chart_id),
                    }
                )
            cells = {side: _difference(first, second, side, channel) for side in SIDES}
            if any(cells.values()):
                diff_rows.append(
                    {"channel": channel, "title": title, "unit": y_label.split("(")[1].split(")")[0], **cells}
                )
    st = []
    for name in SPATIO_TEMPORAL:
        row: dict[str, Any] = {"name": name, "label": ST_LABELS.get(name, name)}
        for side in SIDES:
            a = first.sides[side].spatio_temporal.get(name) if side in first.sides else None
            b = second.sides[side].spatio_temporal.get(name) if side in second.sides else None
            row[side] = {
                "first": None if a is None else a.mean,
                "second": None if b is None else b.mean,
                "diff": None
                if a is None or b is None or a.mean is None or b.mean is None
                else b.mean - a.mean,
            }
        st.append(row)
    return {"charts": charts, "diff_rows": diff_rows, "st_rows": st}
