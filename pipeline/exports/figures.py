"""The clinical curves as a figure (matplotlib; PNG, SVG or PDF), as a gait report draws them.

    clinical_figure(clinical, normal=None, bands=None, title="") -> matplotlib Figure
    write_figure(figure, path)                         format from the suffix (.png, .svg, .pdf)

Layout (Vicon Polygon's sagittal page): rows = angles, moments, powers; columns = pelvis, hip,
knee, ankle. Left is red, right is green (clinical convention); each side is its mean over its
cycles with a light ±1 SD band and a dotted line at its mean foot off; the normal set is the grey
±`n_sd` SD band. Where a side's mean leaves the band, a bar of its colour under the curve marks
the span and the panel title gives the % of the cycle outside. No trunk panel: it would be an
assumption (`ClinicalDoc.trunk`). Figures are built on `matplotlib.figure.Figure` (no pyplot
state), so a server can draw in several threads.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from gaitlab.pipeline.documents.clinical import ClinicalDoc
from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.normative.sets import NormativeSet

SIDE_COLOURS = {"left": "#d62728", "right": "#2ca02c"}  # red left, green right
NORMAL_COLOUR = "#b0b0b0"
GRID = (
    ("pelvis_tilt_deg", "hip_flexion_deg", "knee_flexion_deg", "ankle_dorsiflexion_deg"),
    (None, "hip_extensor_moment_Nm_kg", "knee_extensor_moment_Nm_kg", "ankle_plantarflexor_moment_Nm_kg"),
    (None, "hip_power_W_kg", "knee_power_W_kg", "ankle_power_W_kg"),
)
TITLES = {
    "pelvis_tilt_deg": ("Pelvic tilt", "Post", "Ant", "deg"),
    "hip_flexion_deg": ("Hip flexion", "Ext", "Flex", "deg"),
    "knee_flexion_deg": ("Knee flexion", "Ext", "Flex", "deg"),
    "ankle_dorsiflexion_deg": ("Ankle dorsiflexion", "Plan", "Dors", "deg"),
    "hip_extensor_moment_Nm_kg": ("Hip moment", "Flex", "Ext", "N·m/kg"),
    "knee_extensor_moment_Nm_kg": ("Knee moment", "Flex", "Ext", "N·m/kg"),
    "ankle_plantarflexor_moment_Nm_kg": ("Ankle moment", "Dors", "Plan", "N·m/kg"),
    "hip_power_W_kg": ("Hip power", "Abs", "Gen", "W/kg"),
    "knee_power_W_kg": ("Knee power", "Abs", "Gen", "W/kg"),
    "ankle_power_W_kg": ("Ankle power", "Abs", "Gen", "W/kg"),
}
FORMATS = ("png", "svg", "pdf")


def _array(values: Iterable[float | None]) -> np.ndarray:
    return np.array([np.nan if v is None else v for v in values], dtype=float)


def clinical_figure(
    clinical: ClinicalDoc,
    normal: NormativeSet | None = None,
    bands: dict[str, Any] | None = None,
    title: str = "",
    size_in: tuple[float, float] = (11.0, 8.0),
) -> Figure:
    """The 3 × 4 grid (module docstring). `bands`: `out_of_band(...)` of the same set, to mark
    and count where each side leaves the normal band."""
    figure = Figure(figsize=size_in, layout="constrained")
    percent = np.asarray(clinical.percent, dtype=float)
    axes = figure.subplots(len(GRID), len(GRID[0]), sharex=True)
    for row, channels in enumerate(GRID):
        for column, channel in enumerate(channels):
            panel = axes[row][column]
            if channel is None:
                panel.set_axis_off()
                continue
            _panel(panel, clinical, channel, percent, normal, bands)
    for row, channels in enumerate(GRID):
        for column, channel in enumerate(channels):
            below = row + 1 < len(GRID) and GRID[row + 1][column] is not None
            if channel is not None and not below:  # the lowest panel of each column
                axes[row][column].tick_params(labelbottom=True)
                axes[row][column].set_xlabel("% gait cycle", fontsize=8)
    handles = _legend_handles(normal)
    figure.legend(handles=handles, loc="outside lower center", ncol=3, fontsize=7.5, frameon=False)
    if title:
        figure.suptitle(title, fontsize=11)
    return figure


def _panel(
    panel: Axes,
    clinical: ClinicalDoc,
    channel: str,
    percent: np.ndarray,
    normal: NormativeSet | None,
    bands: dict[str, Any] | None,
) -> None:
    name, low_word, high_word, unit = TITLES[channel]
    if normal is not None and channel in normal.bands:
        mean, sd = normal.bands[channel].at(percent)
        if sd is not None:
            panel.fill_between(percent, mean - sd, mean + sd, color=NORMAL_COLOUR, alpha=0.5, lw=0)
        else:
            panel.plot(percent, mean, color="#808080", lw=1.0, ls="--")
    counts = []
    for side, colour in SIDE_COLOURS.items():
        summary = clinical.sides[side]
        curve = summary.curves.get(channel)
        if curve is None:
            continue
        mean = _array(curve.mean)
        if curve.sd is not None:
            sd = _array(curve.sd)
            panel.fill_between(percent, mean - sd, mean + sd, color=colour, alpha=0.15, lw=0)
        panel.plot(percent, mean, color=colour, lw=1.6)
        stance = summary.spatio_temporal.get("stance_percent")
        if stance is not None and stance.mean is not None:
            panel.axvline(stance.mean, color=colour, lw=0.8, ls=":")
        found = (bands or {}).get("sides", {}).get(side, {}).get(channel)
        if found and found.get("comparable"):
            _mark_outside(panel, percent, np.asarray(found["outside"], bool), colour, side)
            counts.append(f"{side[0].upper()} {found['percent_outside']:.0f}%")
    panel.axhline(0.0, color="black", lw=0.5)
    panel.set_xlim(0, 100)
    panel.set_title(name + (f"\noutside: {', '.join(counts)}" if counts else ""), fontsize=8, linespacing=1.1)
    panel.set_ylabel(f"{low_word} ← {unit} → {high_word}", fontsize=7.5)
    panel.tick_params(labelsize=7)


def _mark_outside(panel: Axes, percent: np.ndarray, outside: np.ndarray, colour: str, side: str) -> None:
    """A bar of the side's colour along the panel's bottom where its mean is outside the band."""
    if not outside.any():
        return
    offset = 0.02 if side == "left" else 0.055
    panel.fill_between(
        percent,
        0,
        1,
        where=outside,
        transform=panel.get_xaxis_transform(),
        color=colour,
        alpha=0.07,
        lw=0,
        step="mid",
    )
    rows = np.where(outside, offset, np.nan)
    panel.plot(
        percent, rows, color=colour, lw=3, transform=panel.get_xaxis_transform(), solid_capstyle="butt"
    )


def _legend_handles(normal: NormativeSet | None) -> list[Line2D | Patch]:
    handles: list[Line2D | Patch] = [
        Line2D([], [], color=SIDE_COLOURS["left"], lw=2, label="left (mean ± SD)"),
        Line2D([], [], color=SIDE_COLOURS["right"], lw=2, label="right (mean ± SD)"),
        Line2D([], [], color="black", lw=0.8, ls=":", label="foot off"),
    ]
    if normal is not None:
        handles.append(Patch(color=NORMAL_COLOUR, alpha=0.5, label=f"normal ±1 SD: {normal.title}"))
        handles.append(Line2D([], [], color="black", lw=3, label="bar: mean outside the band"))
    return handles


def write_figure(figure: Figure, path: str | Path, dpi: int = 150) -> Path:
    """Write `figure` to `path`; the suffix chooses PNG, SVG or PDF."""
    target = Path(path)
    kind = target.suffix.lower().lstrip(".")
    if kind not in FORMATS:
        raise GaitlabError(
            f"cannot write a figure as {target.suffix or 'no suffix'!r}; name the file "
            f"with one of {', '.join('.' + f for f in FORMATS)}"
        )
    if not target.parent.is_dir():
        raise GaitlabError(f"cannot write {target}: folder {target.parent} does not exist")
    figure.savefig(target, format=kind, dpi=dpi)
    return target
