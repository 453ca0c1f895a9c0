"""Server-side SVG charts: the drawn pixels map back to the numbers, text is escaped, gaps stay gaps."""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gaitlab.app.web import charts

SVG = "{http://www.w3.org/2000/svg}"


def _svg(html: str) -> ET.Element:
    """The <svg> element of a chart's <figure> (the figure markup is XHTML-clean)."""
    return ET.fromstring(html).find(f"{SVG}svg") if html.startswith("<figure") else ET.fromstring(html)


def _to_data(svg: ET.Element, points: str) -> np.ndarray:
    a = {k: float(v) for k, v in svg.attrib.items() if k.startswith("data-")}
    xy = np.array([[float(v) for v in p.split(",")] for p in points.split()])
    x = a["data-x0"] + (xy[:, 0] - a["data-px0"]) / (a["data-px1"] - a["data-px0"]) * (
        a["data-x1"] - a["data-x0"]
    )
    y = a["data-y0"] + (xy[:, 1] - a["data-py0"]) / (a["data-py1"] - a["data-py0"]) * (
        a["data-y1"] - a["data-y0"]
    )
    return np.column_stack([x, y])


@pytest.mark.parametrize("low, high", [(0, 50), (-13.2, 61.7), (0.001, 0.0042), (-250, -180), (5, 5)])
def test_nice_ticks_cover_the_range_with_round_steps(low, high):
    ticks = charts.nice_ticks(low, high)
    assert ticks[0] <= low and ticks[-1] >= high and 2 <= len(ticks) <= 12
    steps = np.diff(ticks)
    assert np.allclose(steps, steps[0])
    mantissa = steps[0] / 10 ** np.floor(np.log10(steps[0]))
    assert any(np.isclose(mantissa, m) for m in (1, 2, 2.5, 5))


def test_line_chart_pixels_invert_to_the_data():
    x = np.linspace(0, 50, 51)
    y = 20 * np.sin(x / 8) + 3
    html = charts.line_chart(
        "Knee",
        "% gait cycle",
        "knee angle (°)\nflexion +",
        [charts.Curve("trial", x, y)],
        [charts.Band("normal", x, y - 5, y + 5, "normal-band")],
        [charts.Marker(12.5, "TO")],
        x_range=(0, 50),
    )
    svg = _svg(html)
    line = svg.find(f"{SVG}polyline")
    back = _to_data(svg, line.attrib["points"])
    assert np.allclose(back[:, 0], x, atol=0.01) and np.allclose(back[:, 1], y, atol=0.02)
    band = _to_data(svg, svg.find(f"{SVG}polygon").attrib["points"])
    assert np.allclose(band[:51, 1], y + 5, atol=0.02) and np.allclose(band[51:, 1], (y - 5)[::-1], atol=0.02)
    texts = [t.text for t in svg.iter(f"{SVG}text")]
    assert "knee angle (°)" in texts and "flexion +" in texts and "TO" in texts
    marker = svg.find(f".//{SVG}g[@class='phase-marker']")
    assert float(marker.attrib["data-x"]) == 12.5


def test_nan_gaps_split_the_curve_and_text_is_escaped():
    x = np.arange(10.0)
    y = x.copy()
    y[4:6] = np.nan
    html = charts.line_chart("<script>alert(1)</script>", "x", "y", [charts.Curve("a&b", x, y)])
    assert "<script>" not in html and "&lt;script&gt;" in html
    lines = _svg(html).findall(f"{SVG}polyline")
    assert [len(p.attrib["points"].split()) for p in lines] == [4, 4]


def test_scatter_chart_draws_every_point_and_the_least_squares_line():
    x, y = np.array([1.6, 1.7, 1.8, 1.9]), np.array([10.0, 12.0, 15.0, 16.0])
    svg = _svg(charts.scatter_chart("moments", "height (m)", "RMS (N·m)", x, y, ["a", "b", "c", "d"]))
    points = svg.findall(f"{SVG}circle")
    assert [(float(p.attrib["data-x"]), float(p.attrib["data-y"])) for p in points] == list(
        zip(x, y, strict=True)
    )
    line = svg.find(f"{SVG}line[@class='fit-line']")
    ends = _to_data(svg, f"{line.attrib['x1']},{line.attrib['y1']} {line.attrib['x2']},{line.attrib['y2']}")
    slope, intercept = np.polyfit(x, y, 1)
    assert np.allclose(ends[:, 1], slope * ends[:, 0] + intercept, atol=0.05)


def test_stick_strip_draws_model_and_markers_per_frame():
    frame = {
        "time_s": 0.1,
        "model": {"hip": (0, 900), "lead_knee": (50, 480), "hat_cm": (0, 1250)},
        "markers": {"hip": (5, 905), "lead_knee": (55, 470)},
    }
    html = charts.stick_strip("strip", [frame, {**frame, "time_s": 0.2}])
    assert html.count('class="stick model"') == 4 and html.count('class="stick markers"') == 2
    assert re.search(r">0\.20 s<", html)
    assert charts.stick_strip("empty", []) == ""


finite_or_not = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True, width=32), st.floats(-1e6, 1e6, width=32)
)


@settings(max_examples=60, deadline=None)
@given(st.lists(finite_or_not, min_size=0, max_size=40), st.booleans())
def test_any_numbers_give_well_formed_svg(values, with_band):
    """NaN, inf, constant or empty series never break a chart: it stays parseable XML."""
    y = np.array(values, dtype=float)
    x = np.arange(y.size, dtype=float)
    bands = [charts.Band("b", x, y - 1, y + 1)] if with_band else []
    html = charts.line_chart("t", "x", "y", [charts.Curve("c", x, y)], bands, [charts.Marker(1.0, "m")])
    svg = _svg(html)
    for line in svg.findall(f"{SVG}polyline"):
        assert "nan" not in line.attrib["points"] and "inf" not in line.attrib["points"]
