"""The printed clinical summary: a PDF of 1–2 A4 pages, the model fit as an appendix (reportlab).

    clinical_pdf(header, clinical, normal=None, warnings=(), fit=None) -> bytes

Page 1: who and what (patient, visit, trials, height/mass, normal set, gaitlab version), one line
per joint saying how much of the cycle is outside the normal band, the spatio-temporal table (left
and right mean ± SD, cycles), the % outside per curve, and EVERY warning (processing, curves,
fit), never folded away. Page 2: the curves (`gaitlab.pipeline.exports.figures.clinical_figure`:
left red, right green, the grey normal band, bars where a side leaves it). Appendix (when a fit
is given): the model, its cost, RMS errors and warnings. Text is real PDF text (searchable,
copyable); the figure is a 200 dpi image.
"""

from __future__ import annotations

import io
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any
from xml.sax.saxutils import escape

from reportlab.lib import colors
from reportlab.lib.pagesizes import A4
from reportlab.lib.styles import ParagraphStyle, getSampleStyleSheet
from reportlab.lib.units import mm
from reportlab.lib.utils import ImageReader
from reportlab.platypus import Image, KeepTogether, PageBreak, Paragraph, SimpleDocTemplate, Table, TableStyle

from gaitlab.pipeline.clinical.out_of_band import joint_summaries, out_of_band
from gaitlab.pipeline.documents.clinical import CHANNELS, ClinicalDoc, StatDoc
from gaitlab.pipeline.exports.figures import TITLES, clinical_figure
from gaitlab.pipeline.normative.sets import NormativeSet

TABLE_ROWS = (
    ("cadence_steps_min", "Cadence", "steps/min", 1),
    ("speed_m_s", "Walking speed", "m/s", 2),
    ("stride_time_s", "Stride time", "s", 2),
    ("step_time_s", "Step time", "s", 2),
    ("stride_length_m", "Stride length", "m", 2),
    ("step_length_m", "Step length", "m", 2),
    ("stance_percent", "Stance (foot off)", "% cycle", 1),
    ("swing_percent", "Swing", "% cycle", 1),
    ("opposite_foot_off_percent", "Opposite foot off", "% cycle", 1),
    ("opposite_foot_contact_percent", "Opposite foot contact", "% cycle", 1),
    ("single_support_percent", "Single support", "% cycle", 1),
    ("double_support_percent", "Double support", "% cycle", 1),
)
LEFT_RED, RIGHT_GREEN = colors.HexColor("#d62728"), colors.HexColor("#2ca02c")


Styles = dict[str, Any]  # name → reportlab ParagraphStyle (reportlab has no stubs)
Bands = dict[str, Any] | None  # `clinical.out_of_band.out_of_band(...)`, or None without a normal set


@dataclass(frozen=True)
class ReportHeader:
    """Who and what the summary is about (plain strings: the caller formats dates)."""

    patient: str
    patient_id: str = ""
    visit: str = ""  # label, e.g. "pre-op"
    visit_date: str = ""
    visit_notes: str = ""
    trials: tuple[str, ...] = ()
    height_m: float | None = None
    mass_kg: float | None = None
    generated: str = ""  # e.g. "2026-12-18 14:02 UTC, gaitlab 0.9.1"
    extra: dict[str, Any] = field(default_factory=dict)


def _styles() -> Styles:
    base = getSampleStyleSheet()
    return {
        "title": ParagraphStyle("t", parent=base["Title"], fontSize=15, spaceAfter=2 * mm),
        "h": ParagraphStyle(
            "h", parent=base["Heading3"], fontSize=10.5, spaceBefore=3 * mm, spaceAfter=1 * mm
        ),
        "body": ParagraphStyle("b", parent=base["BodyText"], fontSize=8.5, leading=10.5),
        "warn": ParagraphStyle(
            "w", parent=base["BodyText"], fontSize=8.5, leading=10.5, textColor=colors.HexColor("#8a4b00")
        ),
        "small": ParagraphStyle(
            "s", parent=base["BodyText"], fontSize=7, leading=8.5, textColor=colors.HexColor("#555555")
        ),
    }


def clinical_pdf(
    header: ReportHeader,
    clinical: ClinicalDoc,
    normal: NormativeSet | None = None,
    warnings: list[str] | tuple[str, ...] = (),
    fit: dict[str, Any] | None = None,
) -> bytes:
    """The PDF (module docstring) as bytes."""
    styles = _styles()
    bands = out_of_band(clinical, normal) if normal is not None else None
    story: list[Any] = [
        Paragraph("Clinical gait summary", styles["title"]),
        _header_table(header, normal, styles),
    ]
    story += _glance(bands, styles)
    story.append(_side_by_side(clinical, bands, styles))
    story += _warnings(list(warnings) + list(clinical.warnings) + [clinical.trunk], styles)
    story += [
        PageBreak(),
        Paragraph("Sagittal curves", styles["h"]),
        _figure(clinical, normal, bands, header),
    ]
    story.append(Paragraph(_legend_text(clinical, normal), styles["small"]))
    if fit is not None:
        story += [PageBreak()] + _fit_appendix(fit, styles)
    out = io.BytesIO()
    document = SimpleDocTemplate(
        out,
        pagesize=A4,
        leftMargin=14 * mm,
        rightMargin=14 * mm,
        topMargin=12 * mm,
        bottomMargin=14 * mm,
        title="Clinical gait summary",
        author="gaitlab",
        subject=header.patient,
    )
    document.build(story, onFirstPage=_footer(header), onLaterPages=_footer(header))
    return out.getvalue()


def _p(text: object, style: Any) -> Paragraph:
    return Paragraph(escape(str(text)), style)


def _header_table(header: ReportHeader, normal: NormativeSet | None, styles: Styles) -> Table:
    size = (
        " / ".join(
            x
            for x in (
                f"{header.height_m:.2f} m" if header.height_m else "",
                f"{header.mass_kg:.1f} kg" if header.mass_kg else "",
            )
            if x
        )
        or "not given"
    )
    rows = [
        ("Patient", header.patient + (f"  (ID {header.patient_id})" if header.patient_id else "")),
        ("Visit", " — ".join(x for x in (header.visit_date, header.visit) if x) or "not given"),
        ("Notes", header.visit_notes or "—"),
        ("Trials", ", ".join(header.trials) or "—"),
        ("Height / mass", size),
        ("Normal band", normal.title if normal is not None else "none chosen"),
    ]
    rows += [(k, v) for k, v in header.extra.items()]
    table = Table(
        [[_p(k, styles["body"]), _p(v, styles["body"])] for k, v in rows], colWidths=[32 * mm, 150 * mm]
    )
    table.setStyle(
        TableStyle(
            [
                ("VALIGN", (0, 0), (-1, -1), "TOP"),
                ("BOTTOMPADDING", (0, 0), (-1, -1), 1),
                ("TOPPADDING", (0, 0), (-1, -1), 1),
                ("TEXTCOLOR", (0, 0), (0, -1), colors.HexColor("#555555")),
            ]
        )
    )
    return table


def _glance(bands: Bands, styles: Styles) -> list[Any]:
    if bands is None:
        return [_p("No normal band chosen: nothing is marked as outside normal.", styles["body"])]
    lines = joint_summaries(bands)
    out = [Paragraph("At a glance", styles["h"])]
    out += [_p(line, styles["body"]) for line in lines.values()] or [
        _p("Every curve lies inside the band.", styles["body"])
    ]
    return out


def _side_by_side(clinical: ClinicalDoc, bands: Bands, styles: Styles) -> Table:
    """The spatio-temporal table and (with a normal set) the % outside per curve, side by side."""
    left = [
        Paragraph("Spatio-temporal parameters (mean ± SD, cycles)", styles["h"]),
        _st_table(clinical, styles),
    ]
    right = [
        Paragraph("% of the cycle outside the band", styles["h"]),
        _band_table(bands, styles) if bands is not None else _p("no normal set", styles["body"]),
    ]
    outer = Table([[left, right]], colWidths=[117 * mm, 65 * mm])
    outer.setStyle(
        TableStyle(
            [
                ("VALIGN", (0, 0), (-1, -1), "TOP"),
                ("LEFTPADDING", (0, 0), (-1, -1), 0),
                ("RIGHTPADDING", (0, 0), (-1, -1), 2),
            ]
        )
    )
    return outer


def _stat(stat: StatDoc | None, digits: int) -> str:
    if stat is None or stat.mean is None:
        return "—"
    sd = f" ± {stat.sd:.{digits}f}" if stat.sd is not None else ""
    return f"{stat.mean:.{digits}f}{sd} ({stat.n})"


def _st_table(clinical: ClinicalDoc, styles: Styles) -> Table:
    left, right = clinical.sides["left"].spatio_temporal, clinical.sides["right"].spatio_temporal
    rows = [["Parameter", "Unit", "Left", "Right"]]
    rows += [
        [label, unit, _stat(left.get(name), digits), _stat(right.get(name), digits)]
        for name, label, unit, digits in TABLE_ROWS
    ]
    rows.append(
        ["Gait cycles", "", str(clinical.sides["left"].n_cycles), str(clinical.sides["right"].n_cycles)]
    )
    rows.append(
        [
            "… with plate kinetics",
            "",
            str(clinical.sides["left"].n_kinetic_cycles),
            str(clinical.sides["right"].n_kinetic_cycles),
        ]
    )
    table = Table(rows, colWidths=[38 * mm, 16 * mm, 30 * mm, 30 * mm], repeatRows=1)
    table.setStyle(
        _grid_style([("TEXTCOLOR", (2, 0), (2, 0), LEFT_RED), ("TEXTCOLOR", (3, 0), (3, 0), RIGHT_GREEN)])
    )
    return table


def _grid_style(extra: list[tuple[Any, ...]] | None = None) -> TableStyle:
    return TableStyle(
        [
            ("FONTSIZE", (0, 0), (-1, -1), 8),
            ("FONTNAME", (0, 0), (-1, 0), "Helvetica-Bold"),
            ("LINEBELOW", (0, 0), (-1, 0), 0.6, colors.black),
            ("LINEBELOW", (0, -1), (-1, -1), 0.3, colors.grey),
            ("ROWBACKGROUNDS", (0, 1), (-1, -1), [colors.white, colors.HexColor("#f3f3f3")]),
            ("TOPPADDING", (0, 0), (-1, -1), 1.2),
            ("BOTTOMPADDING", (0, 0), (-1, -1), 1.2),
        ]
        + (extra or [])
    )


def _band_table(bands: dict[str, Any], styles: Styles) -> Table:
    rows = [["Curve", "Left", "Right"]]
    for channel in CHANNELS:
        cells = []
        for side in ("left", "right"):
            found = bands["sides"].get(side, {}).get(channel)
            cells.append(
                "—"
                if not found
                else (f"{found['percent_outside']:.0f} %" if found.get("comparable") else "no SD")
            )
        if any(c != "—" for c in cells):
            rows.append([TITLES[channel][0]] + cells)
    table = Table(rows, colWidths=[29 * mm, 17 * mm, 17 * mm], repeatRows=1)
    table.setStyle(
        _grid_style([("TEXTCOLOR", (1, 0), (1, 0), LEFT_RED), ("TEXTCOLOR", (2, 0), (2, 0), RIGHT_GREEN)])
    )
    return table


def _warnings(warnings: list[str], styles: Styles) -> list[Any]:
    unique = list(dict.fromkeys(w for w in warnings if w))
    out = [Paragraph(f"Warnings and notes ({len(unique)})", styles["h"])]
    out += [_p(f"• {w}", styles["warn"]) for w in unique] or [_p("none", styles["body"])]
    return [KeepTogether(out[:3])] + out[3:]


def _figure(clinical: ClinicalDoc, normal: NormativeSet | None, bands: Bands, header: ReportHeader) -> Image:
    figure = clinical_figure(clinical, normal, bands, size_in=(7.6, 8.6))
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=200)
    buffer.seek(0)
    width, height = ImageReader(buffer).getSize()
    buffer.seek(0)
    shown_w = 182 * mm
    return Image(buffer, width=shown_w, height=shown_w * height / width)


def _legend_text(clinical: ClinicalDoc, normal: NormativeSet | None) -> str:
    n_left, n_right = clinical.sides["left"].n_cycles, clinical.sides["right"].n_cycles
    text = (
        f"Left red, right green: mean ± 1 SD over {n_left} left and {n_right} right gait cycles "
        f"({clinical.n_trials} trial{'s' if clinical.n_trials != 1 else ''}), 0–100 % from foot contact to foot "
        "contact; dotted lines: mean foot off. Moments are internal, extensor/plantarflexor positive; "
        "moments and powers only over cycles with a clean force-plate contact. Hip flexion is relative "
        "to the pelvis."
    )
    if normal is not None:
        text += f" Grey: {normal.title}, mean ± 1 SD ({normal.citation}). " + "".join(
            f"{n}. " for n in normal.notes
        )
    return escape(text)


def _fit_appendix(fit: dict[str, Any], styles: Styles) -> list[Any]:
    out = [Paragraph("Appendix: model fit (thesis model)", styles["title"])]
    summary = fit.get("summary") or {}
    cost = fit.get("cost") or {}
    rows = [
        ["Item", "Value"],
        ["Model", str(fit.get("model", "—"))],
        ["Cost (total)", _fmt(cost.get("total"))],
        ["RMS segment angle", _fmt(summary.get("segment_angle_deg"), "°")],
        ["RMS joint centre", _fmt(summary.get("joint_centre_mm"), " mm")],
        ["RMS joint moment", _fmt(summary.get("moment_Nm"), " N·m")],
        ["RMS GRF", _fmt(summary.get("grf_percent_bw"), " % BW")],
        [
            "Phases",
            ", ".join(
                f"{p.get('name')} {p.get('start_s', 0):.2f}–{p.get('end_s', 0):.2f} s"
                for p in fit.get("phases") or []
            )
            or "—",
        ],
        ["Code version", str(fit.get("code_version", "—"))],
    ]
    table = Table(
        [[_p(a, styles["body"]), _p(b, styles["body"])] for a, b in rows], colWidths=[50 * mm, 130 * mm]
    )
    table.setStyle(_grid_style())
    out.append(table)
    out += _warnings(list(fit.get("warnings") or []), styles)
    return out


def _fmt(value: float | None, unit: str = "") -> str:
    return "—" if value is None else f"{float(value):.3g}{unit}"


def _footer(header: ReportHeader) -> Callable[[Any, Any], None]:
    def draw(canvas: Any, document: Any) -> None:  # reportlab's Canvas and DocTemplate (no stubs)
        canvas.saveState()
        canvas.setFont("Helvetica", 7)
        canvas.setFillColor(colors.HexColor("#555555"))
        text = f"{header.patient} — {header.visit_date or ''} {header.visit or ''}".strip(" —")
        canvas.drawString(14 * mm, 8 * mm, text)
        canvas.drawRightString(
            A4[0] - 14 * mm, 8 * mm, f"gaitlab clinical summary {header.generated}  —  page {document.page}"
        )
        canvas.restoreState()

    return draw
