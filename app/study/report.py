"""The study's cohort report, per model: thesis Tables 6.1, 6.2, 6.3 (per subject and means),
6.5 (Pearson and Spearman with p-values against height, mass and gait-cycle time) and Figures
6.15–6.17 (each error against each characteristic), as `cohort.json`, one CSV per table, one SVG per
figure and `index.html` (self-contained: inline SVG and CSS, no script, prints on A4), plus the
subjects that failed and why."""

from __future__ import annotations

import csv
import html
import io
import json
from pathlib import Path
from typing import Any

from gaitlab.app.core.text import safe_json
from gaitlab.app.study.store import write_atomic
from gaitlab.pipeline.fit.cohort import CHARACTERISTICS, GROUPS, CohortEntry, cohort_report

LABELS = {
    "segment_angle_deg": "segment angles (°)",
    "joint_centre_mm": "joint centres (mm)",
    "moment_Nm": "joint moments (N·m)",
    "grf_percent_bw": "GRF (%BW)",
    "height_m": "height (m)",
    "mass_kg": "mass (kg)",
    "gait_cycle_s": "gait cycle time (s)",
}
FIGURES = {"height_m": "6.15", "mass_kg": "6.16", "gait_cycle_s": "6.17"}


def _csv(rows: list[dict[str, Any]], columns: list[str]) -> str:
    out = io.StringIO()
    writer = csv.DictWriter(out, columns, extrasaction="ignore", lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    return out.getvalue()


def _flat(tree: dict[str, Any], prefix: str = "") -> list[dict[str, Any]]:
    rows: list[dict[str, Any]] = []
    for key, value in tree.items():
        name = f"{prefix}.{key}" if prefix else key
        rows += _flat(value, name) if isinstance(value, dict) else [{"channel": name, "mean_rms": value}]
    return rows


def write_report(
    folder: Path, model: str, entries: list[CohortEntry], failures: dict[str, str], extra: dict[str, Any]
) -> dict[str, Any]:
    """Write the report files of one model into `folder`; returns the JSON report."""
    report = safe_json({**cohort_report(entries), "model": model, "failures": failures, **extra})
    write_atomic(folder / "cohort.json", json.dumps(report, indent=1))
    subject_cols = ["subject_id", *GROUPS]
    write_atomic(
        folder / "table_6_1.csv",
        _csv(report["table_6_1"] + [{"subject_id": "mean", **report["table_6_1_means"]}], subject_cols),
    )
    write_atomic(
        folder / "table_6_3.csv",
        _csv(report["table_6_3"] + [{"subject_id": "mean", **report["table_6_3_means"]}], subject_cols),
    )
    write_atomic(folder / "table_6_2.csv", _csv(_flat(report["table_6_2"]), ["channel", "mean_rms"]))
    write_atomic(
        folder / "table_6_5.csv",
        _csv(
            report["table_6_5"],
            ["error", "characteristic", "n", "pearson_r", "pearson_p", "spearman_rho", "spearman_p"],
        ),
    )
    write_atomic(
        folder / "failures.csv",
        _csv([{"subject_id": s, "reason": r} for s, r in failures.items()], ["subject_id", "reason"]),
    )
    for char, number in FIGURES.items():
        write_atomic(
            folder / f"figure_{number.replace('.', '_')}.svg",
            figure_svg(report["figures_6_15_6_17"][char], char, number),
        )
    write_atomic(folder / "index.html", page(report))
    return report


def _panel(
    points: list[dict[str, Any]], group: str, char: str, x0: float, y0: float, w: float, h: float
) -> str:
    pts = [
        (p["x"], p["error"], p["subject_id"]) for p in points if p["error"] is not None and p["x"] is not None
    ]
    parts = [
        f'<rect x="{x0}" y="{y0}" width="{w}" height="{h}" fill="none" stroke="#888"/>',
        f'<text x="{x0 + w / 2}" y="{y0 - 6}" text-anchor="middle" font-size="12">{html.escape(LABELS[group])}</text>',
        f'<text x="{x0 + w / 2}" y="{y0 + h + 28}" text-anchor="middle" font-size="11">{html.escape(LABELS[char])}</text>',
    ]
    if not pts:
        return "".join(parts)
    xs, ys = [p[0] for p in pts], [p[1] for p in pts]
    xlo, xhi = min(xs), max(xs)
    ylo, yhi = 0.0, max(ys) * 1.1 or 1.0
    xspan = (xhi - xlo) or 1.0

    def sx(v: float) -> float:
        return x0 + 10 + (v - xlo) / xspan * (w - 20)

    def sy(v: float) -> float:
        return y0 + h - (v - ylo) / (yhi - ylo) * h

    for v, anchor in ((xlo, "start"), (xhi, "end")):
        parts.append(
            f'<text x="{sx(v):.1f}" y="{y0 + h + 14}" text-anchor="{anchor}" font-size="10">{v:.3g}</text>'
        )
    parts.append(f'<text x="{x0 - 4}" y="{y0 + 10}" text-anchor="end" font-size="10">{yhi:.3g}</text>')
    parts.append(f'<text x="{x0 - 4}" y="{y0 + h}" text-anchor="end" font-size="10">0</text>')
    for x, y, sid in pts:
        parts.append(
            f'<circle cx="{sx(x):.1f}" cy="{sy(y):.1f}" r="3.5" fill="#1f5f99">'
            f"<title>{html.escape(sid)}: {y:.3g}</title></circle>"
        )
    return "".join(parts)


def figure_svg(points: dict[str, list[dict[str, Any]]], char: str, number: str) -> str:
    """Figure 6.15/6.16/6.17: the four summary errors (2 × 2 panels) against one characteristic."""
    w, h, pw, ph = 640, 470, 250, 150
    panels = [
        _panel(points[g], g, char, 70 + (i % 2) * 300, 50 + (i // 2) * 210, pw, ph)
        for i, g in enumerate(GROUPS)
    ]
    title = f"Figure {number}: RMS errors against {LABELS[char]} for all subjects"
    return (
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}" '
        f'font-family="sans-serif"><text x="{w / 2}" y="20" text-anchor="middle" font-size="14">'
        f"{html.escape(title)}</text>{''.join(panels)}</svg>"
    )


def _fmt(v: Any, digits: int = 2) -> str:
    if v is None:
        return "—"
    if isinstance(v, float):
        return f"{v:.{digits}f}" if abs(v) >= 1e-3 or v == 0 else f"{v:.1e}"
    return html.escape(str(v))


def _table(rows: list[dict[str, Any]], columns: list[str], headers: list[str], digits: int = 2) -> str:
    head = "".join(f"<th>{html.escape(h)}</th>" for h in headers)
    body = "".join(
        "<tr>" + "".join(f"<td>{_fmt(r.get(c), digits)}</td>" for c in columns) + "</tr>" for r in rows
    )
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


CSS = (
    "body{font-family:sans-serif;margin:2em;max-width:60em}table{border-collapse:collapse;margin:0.5em 0 1.5em}"
    "td,th{border:1px solid #bbb;padding:2px 8px;text-align:right}th{background:#eee}"
    "td:first-child,th:first-child{text-align:left}tr.mean td{font-weight:bold}"
    "@media print{body{margin:0}section{break-inside:avoid}@page{size:A4;margin:15mm}}"
)


def page(report: dict[str, Any]) -> str:
    """The self-contained printable HTML page of a report."""
    group_heads = [LABELS[g] for g in GROUPS]
    mean61 = {"subject_id": "mean", **report["table_6_1_means"]}
    mean63 = {"subject_id": "mean", **report["table_6_3_means"]}
    thesis61 = {"subject_id": "thesis (Table 6.1)", **report["thesis_means"]["table_6_1"]}
    thesis63 = {"subject_id": "thesis (Table 6.3)", **report["thesis_means"]["table_6_3"]}
    failures = report.get("failures") or {}
    fail_html = (
        "<p>Every subject was fitted.</p>"
        if not failures
        else "<ul>"
        + "".join(f"<li><b>{html.escape(s)}</b>: {html.escape(r)}</li>" for s, r in failures.items())
        + "</ul>"
    )
    cols = ["subject_id", *GROUPS]
    tracked = report.get("moments_tracked") or []
    moments_note = (
        ""
        if not tracked
        else f"<p>Joint moments: {len(tracked)} of {report['n_subjects']} fits pulled their moment "
        "nodes toward the trial's own inverse dynamics (the Sum model's default, <code>moment_prior"
        "</code> in each fit document), so their moment column is weakly tracked, not an independent "
        "prediction as in the thesis's Table 6.1 (which tracked kinematics only, §4.5.3); "
        "<code>gaitlab study --moments predicted</code> fits without the pull (docs/fits.md).</p>"
    )
    figures = "".join(
        f"<section>{figure_svg(report['figures_6_15_6_17'][c], c, n)}</section>" for c, n in FIGURES.items()
    )
    run = report.get("run") or {}
    return f"""<!DOCTYPE html><html lang="en"><head><meta charset="utf-8">
<title>gaitlab study: {html.escape(report.get("study", ""))} ({report["model"]} model)</title><style>{
        CSS
    }</style></head><body>
<h1>Cohort report: {html.escape(report.get("study", ""))}</h1>
<p>{report["n_subjects"]} subjects fitted with the {html.escape(report["model"])} model; code version
{html.escape(str(report.get("code_version", "")))}; {html.escape(str(run.get("summary", "")))}</p>
<section><h2>Subjects that failed</h2>{fail_html}</section>
<section><h2>Table 6.1: mean RMS error per subject</h2>
{_table(report["table_6_1"] + [mean61, thesis61], cols, ["subject", *group_heads])}{moments_note}</section>
<section><h2>Table 6.3: mean discontinuity per subject</h2>
{_table(report["table_6_3"] + [mean63, thesis63], cols, ["subject", *group_heads])}</section>
<section><h2>Table 6.5: correlations with subject characteristics</h2>
{
        _table(
            report["table_6_5"],
            ["error", "characteristic", "n", "pearson_r", "pearson_p", "spearman_rho", "spearman_p"],
            ["error", "against", "n", "Pearson r", "p", "Spearman ρ", "p"],
            3,
        )
    }</section>
<section><h2>Table 6.2: mean RMS per channel</h2>
{_table(_flat(report["table_6_2"]), ["channel", "mean_rms"], ["channel", "mean RMS"])}</section>
{figures}
<p>Characteristics in CHARACTERISTICS order: {", ".join(LABELS[c] for c in CHARACTERISTICS)}; the gait-cycle
time is twice the fitted half cycle (the model is symmetric).</p>
</body></html>"""
