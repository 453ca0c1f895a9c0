"""Server-side SVG charts: curves over mean ± SD bands, scatter plots and stick-figure strips.

No JavaScript and nothing fetched: each chart is one self-contained `<svg>` string embedded in the
page (so it prints, and no request leaves the server). Every axis carries its quantity, unit and,
where the quantity has one, its sign convention (e.g. "anticlockwise +, from vertical").

    Curve           a line: x (k,), y (k,), a label and a CSS class (colour and dash in site.css)
    Band            a shaded range: x (k,), low (k,), high (k,) — mean ± SD
    Marker          a vertical line at x with a short label (phase boundaries: TO1, FC1 …)
    line_chart      curves over bands with markers → SVG
    scatter_chart   points with a least-squares line → SVG (thesis Figures 6.15–6.17)
    stick_strip     stick figures at equal time steps, model against markers (Figures 4.13 / 5.9)

Each plotted element has `data-*` attributes giving the axis mapping (`data-x0`, `data-x1`,
`data-px0` …), so a test can turn the drawn pixels back into numbers and compare them with the JSON.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from html import escape
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

WIDTH_PX, HEIGHT_PX = 460, 250
MARGIN = {"left": 64, "right": 12, "top": 26, "bottom": 44}


@dataclass(frozen=True)
class Curve:
    label: str
    x: np.ndarray  # (k,)
    y: np.ndarray  # (k,)
    css: str = "trial"


@dataclass(frozen=True)
class Band:
    label: str
    x: np.ndarray  # (k,)
    low: np.ndarray  # (k,)
    high: np.ndarray  # (k,)
    css: str = "subject-band"


@dataclass(frozen=True)
class Marker:
    x: float
    label: str


@dataclass(frozen=True)
class Axes:
    """Maps data to pixels inside the plot box."""

    x0: float
    x1: float
    y0: float
    y1: float
    width: int = WIDTH_PX
    height: int = HEIGHT_PX
    margin: dict[str, Any] = field(default_factory=lambda: dict(MARGIN))

    @property
    def box(self) -> tuple[float, float, float, float]:
        m = self.margin
        return m["left"], m["top"], self.width - m["right"], self.height - m["bottom"]

    def px(self, x: ArrayLike) -> np.ndarray:
        left, _, right, _ = self.box
        return left + (np.asarray(x, float) - self.x0) / (self.x1 - self.x0) * (right - left)

    def py(self, y: ArrayLike) -> np.ndarray:
        _, top, _, bottom = self.box
        return bottom - (np.asarray(y, float) - self.y0) / (self.y1 - self.y0) * (bottom - top)

    def data_attributes(self) -> str:
        left, top, right, bottom = self.box
        return (
            f'data-x0="{self.x0:g}" data-x1="{self.x1:g}" data-y0="{self.y0:g}" data-y1="{self.y1:g}" '
            f'data-px0="{left:g}" data-px1="{right:g}" data-py0="{bottom:g}" data-py1="{top:g}"'
        )


def nice_ticks(low: float, high: float, count: int = 5) -> np.ndarray:
    """Round tick values (1, 2, 2.5, 5 × 10ⁿ steps) covering [low, high]."""
    if not (math.isfinite(low) and math.isfinite(high)):
        return np.array([0.0, 1.0])
    if high - low <= 1e-9 * max(1.0, abs(low), abs(high)):  # a constant: pad it
        pad = max(1.0, 0.05 * abs(low))
        low, high = low - pad, high + pad
    raw = (high - low) / max(count - 1, 1)
    power = 10.0 ** math.floor(math.log10(raw))
    step = next(s * power for s in (1, 2, 2.5, 5, 10) if s * power >= raw)
    start, stop = math.floor(low / step) * step, math.ceil(high / step) * step
    return np.round(np.arange(start, stop + step / 2, step), 10)


def _finite_range(arrays: Sequence[ArrayLike]) -> tuple[float, float]:
    values = np.concatenate([np.asarray(a, float).ravel() for a in arrays]) if arrays else np.array([])
    values = values[np.isfinite(values)]
    return (float(values.min()), float(values.max())) if values.size else (0.0, 1.0)


def _points(axes: Axes, x: np.ndarray, y: np.ndarray) -> list[str]:
    """Polyline point lists, split at NaN gaps."""
    px, py = axes.px(x), axes.py(y)
    runs, current = [], []
    for a, b in zip(px, py, strict=True):
        if math.isfinite(a) and math.isfinite(b):
            current.append(f"{a:.2f},{b:.2f}")
        elif current:
            runs.append(" ".join(current))
            current = []
    if current:
        runs.append(" ".join(current))
    return runs


def _axis_svg(axes: Axes, x_ticks: np.ndarray, y_ticks: np.ndarray, x_label: str, y_label: str) -> list[str]:
    left, top, right, bottom = axes.box
    out = [f'<rect class="plot-box" x="{left}" y="{top}" width="{right - left}" height="{bottom - top}"/>']
    for t in x_ticks:
        p = axes.px(t)
        out.append(
            f'<line class="grid" x1="{p:.1f}" y1="{top}" x2="{p:.1f}" y2="{bottom}"/>'
            f'<text class="tick" x="{p:.1f}" y="{bottom + 14}" text-anchor="middle">{t:g}</text>'
        )
    for t in y_ticks:
        p = axes.py(t)
        out.append(
            f'<line class="grid" x1="{left}" y1="{p:.1f}" x2="{right}" y2="{p:.1f}"/>'
            f'<text class="tick" x="{left - 5}" y="{p + 4:.1f}" text-anchor="end">{t:g}</text>'
        )
    if axes.y0 < 0 < axes.y1:
        p = axes.py(0.0)
        out.append(f'<line class="zero" x1="{left}" y1="{p:.1f}" x2="{right}" y2="{p:.1f}"/>')
    middle_y = (top + bottom) / 2
    out.append(
        f'<text class="axis-label" x="{(left + right) / 2:.1f}" y="{axes.height - 8}" '
        f'text-anchor="middle">{escape(x_label)}</text>'
    )
    for offset, line in zip((11, 23), y_label.split("\n")[:2], strict=False):  # one or two lines
        css = "axis-label" if offset == 11 else "axis-note"
        out.append(
            f'<text class="{css}" transform="translate({offset} {middle_y:.1f}) rotate(-90)" '
            f'text-anchor="middle">{escape(line)}</text>'
        )
    return out


def line_chart(
    title: str,
    x_label: str,
    y_label: str,
    curves: list[Curve],
    bands: Sequence[Band] = (),
    markers: Sequence[Marker] = (),
    *,
    x_range: tuple[float, float] | None = None,
    chart_id: str = "",
) -> str:
    """Curves over bands with vertical phase markers, as an SVG string (axes labelled with units)."""
    x_low, x_high = x_range or _finite_range([c.x for c in curves] + [b.x for b in bands])
    y_low, y_high = _finite_range([c.y for c in curves] + [b.low for b in bands] + [b.high for b in bands])
    x_ticks, y_ticks = nice_ticks(x_low, x_high, 6), nice_ticks(y_low, y_high, 5)
    axes = Axes(float(x_low), float(x_high), float(y_ticks[0]), float(y_ticks[-1]))
    if x_range is None:
        axes = Axes(float(x_ticks[0]), float(x_ticks[-1]), axes.y0, axes.y1)
    x_ticks = x_ticks[(x_ticks >= axes.x0 - 1e-9) & (x_ticks <= axes.x1 + 1e-9)]
    body = _axis_svg(axes, x_ticks, y_ticks, x_label, y_label)
    for band in bands:
        body.append(_band_svg(axes, band))
    body += _marker_svg(axes, markers)
    for curve in curves:
        for run in _points(axes, curve.x, curve.y):
            body.append(
                f'<polyline class="curve {escape(curve.css)}" data-label="{escape(curve.label)}" '
                f'points="{run}"><title>{escape(curve.label)}</title></polyline>'
            )
    legend = _legend(curves, bands)
    return _svg(axes, title, body, legend, chart_id)


LABEL_CHAR_PX = 5.6  # the phase labels' advance width at 9.5 px (site.css), generous


def _marker_svg(axes: Axes, markers: Sequence[Marker]) -> list[str]:
    """Vertical phase lines with labels in rows: a label that would overlap the one before it in
    its row goes to the next row down (so close phase starts stay readable)."""
    _, top, right, bottom = axes.box
    rows_end: list[float] = []  # the right edge (px) of the last label in each row
    out = []
    for marker in sorted(markers, key=lambda m: m.x):
        p = float(axes.px(marker.x))
        width = LABEL_CHAR_PX * len(marker.label) + 4
        right_edge = p + width > right
        start, end = (p - width, p) if right_edge else (p, p + width)
        row = next((i for i, edge in enumerate(rows_end) if start > edge), len(rows_end))
        if row == len(rows_end):
            rows_end.append(end)
        rows_end[row] = end
        anchor, text_x = ("end", p - 2) if right_edge else ("start", p + 2)
        out.append(
            f'<g class="phase-marker" data-x="{marker.x:g}"><line x1="{p:.1f}" y1="{top}" '
            f'x2="{p:.1f}" y2="{bottom}"/><text x="{text_x:.1f}" y="{top + 10 + 11 * row}" '
            f'text-anchor="{anchor}">{escape(marker.label)}</text></g>'
        )
    return out


def _band_svg(axes: Axes, band: Band) -> str:
    x, low, high = (np.asarray(v, float) for v in (band.x, band.low, band.high))
    keep = np.isfinite(x) & np.isfinite(low) & np.isfinite(high)
    if not keep.any():
        return ""
    upper = [f"{a:.2f},{b:.2f}" for a, b in zip(axes.px(x[keep]), axes.py(high[keep]), strict=True)]
    lower = [
        f"{a:.2f},{b:.2f}" for a, b in zip(axes.px(x[keep][::-1]), axes.py(low[keep][::-1]), strict=True)
    ]
    return (
        f'<polygon class="band {escape(band.css)}" data-label="{escape(band.label)}" '
        f'points="{" ".join(upper + lower)}"><title>{escape(band.label)}</title></polygon>'
    )


def _legend(curves: Sequence[Curve], bands: Sequence[Band]) -> str:
    items = [f'<span class="key {escape(b.css)}"></span>{escape(b.label)}' for b in bands]
    seen = set()
    for c in curves:
        if c.label not in seen:
            seen.add(c.label)
            items.append(f'<span class="key line {escape(c.css)}"></span>{escape(c.label)}')
    return "".join(f"<li>{item}</li>" for item in items)


def _svg(axes: Axes, title: str, body: list[str], legend: str, chart_id: str) -> str:
    ident = f' id="{escape(chart_id)}"' if chart_id else ""
    return (
        f'<figure class="chart"{ident}><svg xmlns="http://www.w3.org/2000/svg" role="img" '
        f'viewBox="0 0 {axes.width} {axes.height}" {axes.data_attributes()} '
        f'aria-label="{escape(title)}"><text class="chart-title" x="{axes.margin["left"]}" y="16">'
        f"{escape(title)}</text>{''.join(body)}</svg>"
        f'<figcaption><ul class="legend">{legend}</ul></figcaption></figure>'
    )


def scatter_chart(
    title: str,
    x_label: str,
    y_label: str,
    x: np.ndarray,
    y: np.ndarray,
    labels: list[str],
    *,
    chart_id: str = "",
) -> str:
    """Points with their least-squares line (thesis Figures 6.15–6.17: error against a characteristic)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    keep = np.isfinite(x) & np.isfinite(y)
    x_ticks = nice_ticks(*_finite_range([x[keep]]), 5)
    y_ticks = nice_ticks(*_finite_range([y[keep], [0.0]]), 5)
    axes = Axes(float(x_ticks[0]), float(x_ticks[-1]), float(y_ticks[0]), float(y_ticks[-1]))
    body = _axis_svg(axes, x_ticks, y_ticks, x_label, y_label)
    if keep.sum() >= 2 and np.ptp(x[keep]) > 0:
        slope, intercept = np.polyfit(x[keep], y[keep], 1)
        ends = np.array([x[keep].min(), x[keep].max()])  # over the data, not past it
        (a, b), (c, d) = zip(axes.px(ends), axes.py(slope * ends + intercept), strict=True)
        body.append(f'<line class="fit-line" x1="{a:.2f}" y1="{b:.2f}" x2="{c:.2f}" y2="{d:.2f}"/>')
    for xi, yi, label in zip(x[keep], y[keep], np.asarray(labels, dtype=object)[keep], strict=True):
        body.append(
            f'<circle class="point" cx="{axes.px(xi):.2f}" cy="{axes.py(yi):.2f}" r="4" '
            f'data-x="{xi:g}" data-y="{yi:g}"><title>{escape(str(label))}: '
            f"{yi:.2f}</title></circle>"
        )
    legend = '<li><span class="key dot"></span>subject</li><li><span class="key line fit"></span>least squares</li>'
    return _svg(axes, title, body, legend, chart_id)


STICK_ORDER = ("lead_met", "lead_ankle", "lead_knee", "hip", "trail_knee", "trail_ankle", "trail_met")


def _cell_px(
    xy: tuple[float, float], *, centre_x: float, hip_x: float, ground_y: float, scale: float
) -> tuple[float, float]:
    """A sagittal point (mm) in its strip cell's pixels: x about the cell's hip, y up from the ground."""
    return centre_x + (xy[0] - hip_x) * scale, ground_y - xy[1] * scale


def stick_strip(title: str, frames: list[dict[str, Any]], *, chart_id: str = "") -> str:
    """Stick figures side by side at equal time steps: model (solid) against markers (dotted).

    `frames` is a list of {"time_s", "model": {joint: (x, y)}, "markers": {joint: (x, y)}} in mm in
    the sagittal frame (thesis Figures 4.13 and 5.9). Each figure is drawn about its own hip so the
    strip reads left to right in time; a 1:1 aspect keeps angles true."""
    if not frames:
        return ""
    cell_px, height_px = 150, 290
    scale = 180.0 / 1000.0  # px per mm: a 1 m tall figure is 180 px
    width = cell_px * len(frames)
    parts = []
    for index, frame in enumerate(frames):
        centre_x, ground_y = cell_px * (index + 0.5), height_px - 24
        for kind in ("markers", "model"):
            joints = frame.get(kind) or {}
            hip = joints.get("hip")
            if hip is None:
                continue
            hip_x = frame.get("model", {}).get("hip", hip)[0]
            point = functools.partial(
                _cell_px, centre_x=centre_x, hip_x=hip_x, ground_y=ground_y, scale=scale
            )
            chain = [point(joints[name]) for name in STICK_ORDER if name in joints]
            coords = " ".join(f"{a:.1f},{b:.1f}" for a, b in chain)
            parts.append(f'<polyline class="stick {kind}" points="{coords}"/>')
            if "hat_cm" in joints:
                (a, b), (c, d) = point(joints["hip"]), point(joints["hat_cm"])
                parts.append(
                    f'<line class="stick {kind}" x1="{a:.1f}" y1="{b:.1f}" x2="{c:.1f}" y2="{d:.1f}"/>'
                )
        parts.append(
            f'<text class="tick" x="{centre_x:.0f}" y="{height_px - 6}" text-anchor="middle">'
            f"{frame['time_s']:.2f} s</text>"
        )
    parts.append(f'<line class="ground" x1="0" y1="{height_px - 24}" x2="{width}" y2="{height_px - 24}"/>')
    legend = (
        '<li><span class="key line model"></span>model (predicted)</li>'
        '<li><span class="key line markers"></span>markers (experimental mean)</li>'
    )
    ident = f' id="{escape(chart_id)}"' if chart_id else ""
    return (
        f'<figure class="chart strip"{ident}><svg xmlns="http://www.w3.org/2000/svg" role="img" '
        f'viewBox="0 0 {width} {height_px}" aria-label="{escape(title)}"><text class="chart-title" '
        f'x="4" y="14">{escape(title)}</text>{"".join(parts)}</svg>'
        f'<figcaption><ul class="legend">{legend}</ul> Sagittal plane, progression to the right, '
        f"each figure centred on the model hip; 1 m = 180 px.</figcaption></figure>"
    )
