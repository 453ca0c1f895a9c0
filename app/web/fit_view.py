"""The subject report's fit part, from one `gaitlab.fit.v1` document (contracts.md, `gaitlab fit`).

fit_charts(fit)            predicted curves over the experimental mean ± 1 SD, phase boundaries marked
rms_table(fit)             the RMS errors laid out as thesis Appendix A.7 (Tables A.3, A.5, …)
discontinuity_table(fit)   TO1/FC1/TO2/FC2 and their mean, as Tables A.4, A.6, …
sd_fractions(fit)          share of the fit's time each channel lies within ±1 and ±2 SD (§5.7)
stick_frames(fit, n)       model against the experimental joint centres at n equal time steps
"""

from __future__ import annotations

import functools
from collections.abc import Iterator, Sequence
from typing import Any

import numpy as np

from gaitlab.app.web.charts import Band, Curve, Marker, line_chart

UNITS = {
    "joint_centres_mm": ("Joint centre positions", "mm"),
    "segment_angles_deg": ("Segment angles", "°"),
    "moments_Nm": ("Joint moments", "N·m"),
    "grf_percent_bw": ("GRF", "%BW"),
}
SIGNS = {
    "joint_centres_mm": "sagittal frame: x forward, y up",
    "segment_angles_deg": "from vertical, anticlockwise +",
    "moments_Nm": "on the distal segment, anticlockwise + (plantarflexor −)",
    "grf_percent_bw": "on the body: x forward +, y up +",
}
RMS_ROWS = {
    "joint_centres_mm": ("met", "ankle", "knee", "hip", "hat"),
    "segment_angles_deg": ("foot", "tibia", "femur", "hat"),
    "moments_Nm": ("ankle", "knee", "hip"),
    "grf_percent_bw": ("y", "x"),
}
LIMBS = ("lead_stance", "trail_swing")


def _leaves(tree: Any, path: tuple[str, ...] = ()) -> Iterator[tuple[tuple[str, ...], Any]]:
    """(path, values) for every numeric leaf list of a nested channel dict; [[x, y]] splits into x, y."""
    if isinstance(tree, dict):
        if set(tree) >= {"mean", "sd"}:
            yield path, tree
            return
        for key, value in tree.items():
            yield from _leaves(value, path + (str(key),))
    elif isinstance(tree, list) and tree:
        first = next((v for v in tree if v is not None), None)
        if isinstance(first, (list, tuple)) and len(first) == 2:
            for index, axis in enumerate("xy"):
                yield path + (axis,), [None if v is None else v[index] for v in tree]
        elif isinstance(first, (int, float)):
            yield path, tree


def _experimental(
    experimental: dict[str, Any], path: tuple[str, ...]
) -> tuple[np.ndarray, np.ndarray] | None:
    """Mean and SD arrays of the experimental channel at `path` (mean/sd may hold [x, y] pairs)."""
    node, axis = experimental, None
    for part in path:
        if isinstance(node, dict) and part in node:
            node = node[part]
        elif part in ("x", "y") and isinstance(node, dict) and "mean" in node:
            axis = "xy".index(part)
        else:
            return None
    if not (isinstance(node, dict) and "mean" in node and "sd" in node):
        return None

    def pick(seq: list[Any]) -> np.ndarray:
        return np.array([np.nan if v is None else (v[axis] if axis is not None else v) for v in seq], float)

    return pick(node["mean"]), pick(node["sd"])


def channels(fit: dict[str, Any], *, with_target_only: bool = True) -> list[dict[str, Any]]:
    """[{group, path, predicted (k,), mean (k,) | None, sd (k,) | None}] per predicted channel; with
    `with_target_only` False also the channels without an experimental target (mean/sd None)."""
    predicted, experimental = fit.get("predicted") or {}, fit.get("experimental") or {}
    out = []
    for group in UNITS:
        for path, values in _leaves(predicted.get(group) or {}):
            target = _experimental(experimental.get(group) or {}, path)
            pred = np.array([np.nan if v is None else v for v in values], float)
            if target is None or target[0].shape != pred.shape:
                if with_target_only:
                    continue
                mean, sd = None, None
            else:
                mean, sd = target
            out.append({"group": group, "path": path, "predicted": pred, "mean": mean, "sd": sd})
    return out


PHASE_SHORT = {
    "ds_heel_rocker": "DS heel",
    "ds_heel_toe_rocker": "DS heel-toe",
    "ds_toe_rocker": "DS toe",
    "ss_foot_flat": "SS flat",
    "ss_heel_rise": "SS heel rise",
}
X_LABEL = "% gait cycle (0 = lead foot contact, 50 = trailing foot contact)"


def cycle_percent(fit: dict[str, Any], time_s: np.ndarray) -> np.ndarray:
    """Times of the fit's half cycle as % of the gait cycle: its start 0 %, its end 50 %."""
    if time_s.size < 2 or not np.isfinite(time_s).all() or time_s[-1] <= time_s[0]:
        return time_s
    return 50.0 * (time_s - time_s[0]) / (time_s[-1] - time_s[0])


def phase_markers(fit: dict[str, Any]) -> list[Marker]:
    time_s = np.asarray((fit.get("predicted") or {}).get("time_s") or [], float)
    marks = []
    for phase in fit.get("phases") or []:
        at = (
            cycle_percent(fit, np.array([time_s[0], float(phase["start_s"]), time_s[-1]]))[1]
            if time_s.size > 1
            else float(phase["start_s"])
        )
        marks.append(
            Marker(float(at), PHASE_SHORT.get(str(phase["name"]), str(phase["name"]).replace("_", " ")))
        )
    return marks


def _assumed(group: str, path: tuple[str, ...]) -> bool:
    """The trial's HAT (trunk) angle: gaitlab reads no trunk markers, so processing holds it
    upright — an assumption the chart must show as such (a dashed line, no SD band)."""
    return group == "segment_angles_deg" and bool(path) and path[0] == "hat"


def fit_charts(fit: dict[str, Any]) -> list[dict[str, Any]]:
    time_s = cycle_percent(fit, np.asarray((fit.get("predicted") or {}).get("time_s") or [], float))
    markers, charts = phase_markers(fit), []
    for channel in channels(fit, with_target_only=False):
        group, path = channel["group"], channel["path"]
        title_group, unit = UNITS[group]
        name = " ".join(path).replace("_", " ")
        curves, bands = [Curve("predicted", time_s, channel["predicted"], "predicted")], []
        if channel["mean"] is not None and _assumed(group, path):
            curves.insert(
                0,
                Curve(
                    "trial: assumed upright (no trunk markers), not measured",
                    time_s,
                    channel["mean"],
                    "experimental-mean",
                ),
            )
        elif channel["mean"] is not None:
            bands = [
                Band(
                    "experimental mean ±1 SD",
                    time_s,
                    channel["mean"] - channel["sd"],
                    channel["mean"] + channel["sd"],
                    "experimental-band",
                )
            ]
            curves.insert(0, Curve("experimental mean", time_s, channel["mean"], "experimental-mean"))
        else:
            curves[0] = Curve(
                "predicted (no experimental target in this fit)", time_s, channel["predicted"], "predicted"
            )
        chart_id = "fit-" + "-".join((group,) + path).replace("_", "-")
        span = (float(np.nanmin(time_s)), float(np.nanmax(time_s))) if time_s.size > 1 else None
        charts.append(
            {
                "group": title_group,
                "id": chart_id,
                "svg": line_chart(
                    f"{name} ({unit})",
                    X_LABEL,
                    f"{name} ({unit})\n{SIGNS[group]}",
                    curves,
                    bands,
                    markers,
                    x_range=span,
                    chart_id=chart_id,
                ),
            }
        )
    return charts


def sd_fractions(fit: dict[str, Any]) -> list[dict[str, Any]]:
    """Per channel, the fraction of the fit's time within ±1 SD and ±2 SD of the experimental mean (§5.7).

    The document's own `within_sd` ({"group.channel[.axis]": {within_1sd, within_2sd}}) when it has
    one, else `computed_sd_fractions(fit)`."""
    own = fit.get("within_sd")
    if not isinstance(own, dict) or not own:
        return computed_sd_fractions(fit)
    rows = []
    for key, value in own.items():
        group, _, channel = key.partition(".")
        rows.append(
            {
                "group": UNITS.get(group, (group,))[0],
                "channel": channel.replace(".", " "),
                "within_1sd": _number(value.get("within_1sd")),
                "within_2sd": _number(value.get("within_2sd")),
            }
        )
    order = list(UNITS)
    return sorted(rows, key=lambda r: next((i for i, g in enumerate(order) if UNITS[g][0] == r["group"]), 9))


def computed_sd_fractions(fit: dict[str, Any]) -> list[dict[str, Any]]:
    """Share of samples with |predicted − mean| ≤ 1 SD and ≤ 2 SD per channel, samples whose SD is zero
    or missing left out: the page's own count from `predicted` and `experimental`."""
    rows = []
    for channel in channels(fit):
        error = np.abs(channel["predicted"] - channel["mean"])
        sd = channel["sd"]
        valid = np.isfinite(error) & np.isfinite(sd) & (sd > 0)
        if not valid.any():
            continue
        rows.append(
            {
                "group": UNITS[channel["group"]][0],
                "channel": " ".join(channel["path"]),
                "within_1sd": float(np.mean(error[valid] <= sd[valid])),
                "within_2sd": float(np.mean(error[valid] <= 2 * sd[valid])),
            }
        )
    return rows


def _number(value: float | None) -> float | None:
    return None if value is None else float(value)


def rms_table(fit: dict[str, Any]) -> list[dict[str, Any]]:
    """Rows {group, unit, name, axis, lead_stance, trail_swing} in Table A.3's order."""
    rms, rows = fit.get("rms") or {}, []
    for group, names in RMS_ROWS.items():
        title, unit = UNITS[group]
        for name in names:
            node = (rms.get(group) or {}).get(name)
            if node is None:
                continue
            if group == "joint_centres_mm":
                for axis in ("x", "y"):
                    rows.append(
                        {
                            "group": title,
                            "unit": unit,
                            "name": name,
                            "axis": axis,
                            **{limb: _number((node.get(limb) or {}).get(axis)) for limb in LIMBS},
                        }
                    )
            elif group == "grf_percent_bw":
                rows.append(
                    {
                        "group": title,
                        "unit": unit,
                        "name": "",
                        "axis": name,
                        **{limb: _number(node.get(limb)) for limb in LIMBS},
                    }
                )
            else:
                rows.append(
                    {
                        "group": title,
                        "unit": unit,
                        "name": name,
                        "axis": "",
                        **{limb: _number(node.get(limb)) for limb in LIMBS},
                    }
                )
    return rows


def discontinuity_table(fit: dict[str, Any]) -> tuple[list[str], list[dict[str, Any]]]:
    """(event names, rows {group, unit, name, axis, values [4], mean}) as Table A.4."""
    disc = fit.get("discontinuities") or {}
    events = list(disc.get("events") or ["TO1", "FC1", "TO2", "FC2"])
    rows = []
    for group, (title, unit) in UNITS.items():
        names = RMS_ROWS[group]
        leaves = sorted(_leaves(disc.get(group) or {}), key=functools.partial(_table_rank, names))
        for path, values in leaves:
            numbers = [None if v is None else float(v) for v in values]
            finite = [v for v in numbers if v is not None]
            name, axis = (
                (path[0], path[1])
                if len(path) > 1
                else (("", path[0]) if group == "grf_percent_bw" else (path[0], ""))
            )
            rows.append(
                {
                    "group": title,
                    "unit": unit,
                    "name": name,
                    "axis": axis,
                    "values": numbers,
                    "mean": sum(finite) / len(finite) if finite else None,
                }
            )
    return events, rows


def _table_rank(names: Sequence[str], leaf: tuple[tuple[str, ...], object]) -> tuple[int, tuple[str, ...]]:
    """A (path, values) leaf's place in its table: its first name's row in `names` (unknown names
    last), then the path."""
    path = leaf[0]
    return (names.index(path[0]) if path[0] in names else len(names), path)


def _at(seq: list[Any] | None, index: int) -> Any:
    """seq[index], or None when the series is absent or has a gap there."""
    return seq[index] if seq and seq[index] is not None else None


def stick_frames(fit: dict[str, Any], count: int = 8) -> list[dict[str, Any]]:
    """`count` equally spaced instants of the predicted and experimental-mean joint centres (mm)."""
    predicted = fit.get("predicted") or {}
    time_s = predicted.get("time_s") or []
    model = predicted.get("joint_centres_mm") or {}
    target = (fit.get("experimental") or {}).get("joint_centres_mm") or {}
    if len(time_s) < 2 or not model:
        return []
    frames = []
    for index in np.linspace(0, len(time_s) - 1, count).round().astype(int):
        frame: dict[str, Any] = {"time_s": float(time_s[index]), "model": {}, "markers": {}}
        for name, values in model.items():
            if (point := _at(values, index)) is not None:
                frame["model"][name] = tuple(point)
            if (mean_point := _at((target.get(name) or {}).get("mean"), index)) is not None:
                frame["markers"][name] = tuple(mean_point)
        frames.append(frame)
    return frames
