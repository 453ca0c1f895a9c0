"""The cohort page's numbers, from each subject's latest `gaitlab.fit.v1` document.

cohort_rows(items)      Table 6.1 (mean RMS per group) and Table 6.3 (mean discontinuity per
                        group) per subject; items are (code, height_m, mass_kg, fit document)
table_6_2(rows)         the per-channel RMS (Table A.3 layout) averaged over subjects
correlations(rows)      Table 6.5: Pearson and Spearman (scipy.stats) of each group's RMS with
                        height, mass and gait-cycle time, with p-values; and Figures 6.15–6.17

The groups and the statistics are the pipeline's (`gaitlab.pipeline.fit.cohort`: GROUPS,
correlation), which imports neither CasADi nor numba.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

import numpy as np

from gaitlab.app.web.charts import scatter_chart
from gaitlab.app.web.fit_view import discontinuity_table, rms_table
from gaitlab.pipeline.fit.cohort import GROUPS, correlation

GROUP_TITLES = {
    "segment_angle_deg": ("Segment angles", "°"),
    "joint_centre_mm": ("Joint centre positions", "mm"),
    "moment_Nm": ("Joint moments", "N·m"),
    "grf_percent_bw": ("GRF", "%BW"),
}
DISC_GROUP = {
    "Segment angles": "segment_angle_deg",
    "Joint centre positions": "joint_centre_mm",
    "Joint moments": "moment_Nm",
    "GRF": "grf_percent_bw",
}
CHARACTERISTICS = (
    ("height_m", "Height", "height (m)", "6.15"),
    ("mass_kg", "Mass", "mass (kg)", "6.16"),
    ("gait_cycle_s", "Gait cycle time", "gait-cycle time (s)", "6.17"),
)


def _gait_cycle_s(fit: dict[str, Any]) -> float | None:
    phases = fit.get("phases") or []
    if not phases:
        return None
    return 2.0 * (max(p["end_s"] for p in phases) - min(p["start_s"] for p in phases))


def _finite_mean(values: Iterable[float | None]) -> float | None:
    finite = [v for v in values if v is not None and math.isfinite(v)]
    return sum(finite) / len(finite) if finite else None


def cohort_rows(items: list[tuple[str, float, float, dict[str, Any]]]) -> list[dict[str, Any]]:
    rows = []
    for code, height_m, mass_kg, fit in items:
        summary = fit.get("summary") or {}
        _, disc = discontinuity_table(fit)
        per_group: dict[str, list[float | None]] = {key: [] for key in GROUPS}
        for row in disc:
            per_group[DISC_GROUP[row["group"]]].extend(row["values"])
        rows.append(
            {
                "code": code,
                "height_m": height_m,
                "mass_kg": mass_kg,
                "gait_cycle_s": _gait_cycle_s(fit),
                "rms": {key: summary.get(key) for key in GROUPS},
                "disc": {key: _finite_mean(values) for key, values in per_group.items()},
                "rms_rows": rms_table(fit),
            }
        )
    return rows


def means(rows: list[dict[str, Any]]) -> dict[str, Any]:
    return {
        part: {key: _finite_mean([r[part][key] for r in rows]) for key in GROUPS} for part in ("rms", "disc")
    }


def table_6_2(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    table: dict[tuple[Any, ...], dict[str, Any]] = {}
    for row in rows:
        for entry in row["rms_rows"]:
            key = (entry["group"], entry["name"], entry["axis"])
            slot = table.setdefault(key, {**entry, "lead_stance": [], "trail_swing": []})
            for limb in ("lead_stance", "trail_swing"):
                slot[limb].append(entry[limb])
    return [
        {
            **slot,
            "lead_stance": _finite_mean(slot["lead_stance"]),
            "trail_swing": _finite_mean(slot["trail_swing"]),
        }
        for slot in table.values()
    ]


def correlations(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    out = []
    for field, label, axis_label, figure in CHARACTERISTICS:
        x = [r[field] for r in rows]
        stats_by_group, charts = {}, []
        for key in GROUPS:
            y = [r["rms"][key] for r in rows]
            stats_by_group[key] = correlation(x, y)
            title, unit = GROUP_TITLES[key]
            charts.append(
                scatter_chart(
                    f"{title}: RMS error against {label.lower()}",
                    axis_label,
                    f"mean RMS error ({unit})",
                    np.array([np.nan if v is None else v for v in x], float),
                    np.array([np.nan if v is None else v for v in y], float),
                    [r["code"] for r in rows],
                    chart_id=f"scatter-{field}-{key}",
                )
            )
        out.append(
            {"field": field, "label": label, "figure": figure, "stats": stats_by_group, "charts": charts}
        )
    return out
