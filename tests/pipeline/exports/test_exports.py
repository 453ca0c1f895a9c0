"""Exports of the clinical curves (issue 14.4) on a real trial: CSV, the C3D round trip through
ezc3d, OpenSim .trc/.mot against OpenSim's documented layout, figures, and the PDF summary
rendered to PNG (pypdfium2) and checked for its text and its curves' colours."""

from __future__ import annotations

import csv
import io

import numpy as np
import pytest

from gaitlab.app.cli.main import main
from gaitlab.pipeline.clinical.curves import PERCENT
from gaitlab.pipeline.clinical.frames import clinical_frames
from gaitlab.pipeline.exports.c3d_export import ExportEvent, export_c3d
from gaitlab.pipeline.exports.curves_csv import curves_csv, table_csv
from gaitlab.pipeline.exports.opensim import mot_text, trc_text
from gaitlab.pipeline.exports.pdf_summary import ReportHeader, clinical_pdf
from gaitlab.pipeline.exports.trial_exports import ProcessOptions, export_bytes, figure_bytes
from gaitlab.pipeline.io.read import read_trial
from gaitlab.pipeline.kinematics.normalise import resample
from gaitlab.pipeline.normative.sets import installed_sets, load_normative_set
from gaitlab.pipeline.process import floor_mm, prepare_trial, process_read_trial

from data_paths import real_trial_path

ezc3d = pytest.importorskip("ezc3d")


@pytest.fixture(scope="module")
def pig():
    path = real_trial_path("PiG_Motion3_FF.c3d")
    static = read_trial(real_trial_path("PiG_Calibration3_FF.c3d"))
    trial = read_trial(path)
    document = process_read_trial(trial, path, static_trial=static)
    prepared = prepare_trial(trial, static_trial=static)
    return path, trial, document, prepared


@pytest.fixture(scope="module")
def pig_c3d_export(pig, tmp_path_factory):
    """(the original file and the exported C3D as ezc3d reads them, the exported file's path): one
    export serves the C3D tests."""
    path = pig[0]
    data, _ = export_bytes(
        [str(path)], "c3d", ProcessOptions(static_path=str(real_trial_path("PiG_Calibration3_FF.c3d")))
    )
    out = tmp_path_factory.mktemp("c3d_export") / "out.c3d"
    out.write_bytes(data)
    return ezc3d.c3d(str(path)), ezc3d.c3d(str(out)), out


def test_curves_csv_one_row_per_percent(pig):
    _, _, document, _ = pig
    rows = list(
        csv.DictReader(io.StringIO(curves_csv(document.clinical, load_normative_set("winter-biomac"))))
    )
    assert len(rows) == 101 and [float(r["percent"]) for r in rows] == PERCENT.tolist()
    knee = document.clinical.sides["left"].curves["knee_flexion_deg"]
    assert [float(r["left_knee_flexion_deg_mean"]) for r in rows] == pytest.approx(knee.mean, abs=1e-4)
    assert rows[0]["left_knee_flexion_deg_n_cycles"] == "2"
    assert rows[50]["normal_knee_flexion_deg_sd"] != ""
    table = list(csv.DictReader(io.StringIO(table_csv(document.clinical))))
    assert {r["parameter"] for r in table} >= {"cadence_steps_min", "double_support_percent"}


def test_c3d_export_round_trips_through_ezc3d(pig, pig_c3d_export):
    _, trial, document, prepared = pig
    original, written, out = pig_c3d_export
    point = written["parameters"]["POINT"]
    labels = point["LABELS"]["value"]
    n_original = original["data"]["points"].shape[1]
    assert labels[:n_original] == original["parameters"]["POINT"]["LABELS"]["value"]
    assert np.array_equal(
        written["data"]["points"][:, :n_original], original["data"]["points"], equal_nan=True
    )
    assert np.array_equal(written["data"]["analogs"], original["data"]["analogs"], equal_nan=True)
    assert {"GL_LKneeAngles", "GL_RHipMoment", "GL_LAnklePower", "GL_RHJC"} <= set(labels)
    assert "GL_LKneeAngles" in point["ANGLES"]["value"] and "LKneeAnglesV" in point["ANGLES"]["value"]
    assert "GL_RAnkleMoment" in point["MOMENTS"]["value"] and "GL_LHipPower" in point["POWERS"]["value"]
    frames, _ = clinical_frames(
        trial, prepared, document.clinical, floor_mm(trial, prepared.gait, prepared.markers)
    )
    values = written["data"]["points"][:3, labels.index("GL_LKneeAngles")].T
    assert np.allclose(values, np.nan_to_num(frames["GL_LKneeAngles"]), atol=1e-3)  # float32
    # the stored frames, normalised over a cycle, are the document's curve
    cycle = next(c for c in document.clinical.cycles if c.side == "left" and c.kinetics)
    times = cycle.start_s + PERCENT / 100.0 * (cycle.end_s - cycle.start_s)
    assert resample(trial.time_s, values[:, 0], times) == pytest.approx(
        cycle.curves["knee_flexion_deg"], abs=0.01
    )
    moment = written["data"]["points"][0, labels.index("GL_LAnkleMoment")]
    valid = written["data"]["meta_points"]["residuals"][0, labels.index("GL_LAnkleMoment")] >= 0
    assert valid.sum() > 100 and 1300 < moment[valid].max() < 2200  # N·mm/kg
    assert read_trial(out).n_frames == trial.n_frames  # gaitlab reads it back


def test_c3d_export_writes_the_trials_gait_events(pig, pig_c3d_export):
    """The export's EVENT group holds the events the document's cycles come from, as Nexus writes
    them; ezc3d and gaitlab's own reader read them back; the file's own events are kept aside."""
    _, _, document, _ = pig
    original, written, out = pig_c3d_export
    expected = sorted(document.events, key=lambda e: e.time_s)
    assert len(expected) >= 4 and {e.side for e in expected} == {"left", "right"}
    event = written["parameters"]["EVENT"]
    n = len(expected)
    assert int(np.ravel(event["USED"]["value"])[0]) == n
    assert event["CONTEXTS"]["value"] == [e.side.capitalize() for e in expected]
    assert event["LABELS"]["value"] == [
        {"foot_contact": "Foot Strike", "toe_off": "Foot Off"}[e.kind] for e in expected
    ]
    assert list(event["ICON_IDS"]["value"]) == [1 if e.kind == "foot_contact" else 2 for e in expected]
    assert len(event["DESCRIPTIONS"]["value"]) == n and all(
        d.startswith("gaitlab: foot") for d in event["DESCRIPTIONS"]["value"]
    )
    assert len(event["SUBJECTS"]["value"]) == n and len(event["GENERIC_FLAGS"]["value"]) == n
    times = np.asarray(event["TIMES"]["value"], float)
    assert times.shape == (2, n) and np.all(times[1] < 60.0)  # [minutes, seconds]
    rate_hz = float(np.ravel(written["parameters"]["POINT"]["RATE"]["value"])[0])
    first_s = written["header"]["points"]["first_frame"] / rate_hz
    assert first_s > 1.0  # this file starts late: the offset matters
    assert times[0] * 60 + times[1] - first_s == pytest.approx([e.time_s for e in expected], abs=1e-4)
    kept = written["parameters"]["GL_FILE_EVENT"]
    own = original["parameters"]["EVENT"]
    assert kept["LABELS"]["value"] == own["LABELS"]["value"]
    assert kept["CONTEXTS"]["value"] == own["CONTEXTS"]["value"]
    assert np.array_equal(kept["TIMES"]["value"], own["TIMES"]["value"])
    back = read_trial(out).events  # gaitlab's reader: Nexus-style labels and contexts
    assert [(e.side, e.kind) for e in back] == [(e.side, e.kind) for e in expected]
    assert [e.time_s for e in back] == pytest.approx([e.time_s for e in expected], abs=1e-4)


def test_c3d_export_adds_an_event_group_to_a_file_without_one(tmp_path):
    """A source without events (no EVENT group at all) gets one with ints kept ints, long times
    split into [minutes, seconds], and no GL_FILE_EVENT group (there was nothing to keep)."""
    source = real_trial_path("PiG_Calibration3_FF.c3d")  # a static trial: no EVENT group
    bare = ezc3d.c3d(str(source))
    assert "EVENT" not in bare["parameters"]
    n_frames = bare["data"]["points"].shape[2]
    events = [
        ExportEvent("right", "foot_contact", 0.25, "force_plate"),
        ExportEvent("left", "toe_off", 0.125, "kinematic"),
        ExportEvent("left", "foot_contact", 75.5, "file"),  # past a minute: [1, 15.5 + first frame]
    ]
    out = export_c3d(
        source, {"GL_X": np.zeros((n_frames, 3))}, {"GL_X": "marker"}, tmp_path / "o.c3d", events
    )
    written = ezc3d.c3d(str(out))["parameters"]
    event = written["EVENT"]
    assert "GL_FILE_EVENT" not in written
    assert event["CONTEXTS"]["value"] == ["Left", "Right", "Left"]
    assert event["LABELS"]["value"] == ["Foot Off", "Foot Strike", "Foot Strike"]
    assert event["DESCRIPTIONS"]["value"][0] == "gaitlab: foot off from marker kinematics"
    assert event["ICON_IDS"]["type"] == 2 and list(event["ICON_IDS"]["value"]) == [2, 1, 1]
    times = np.asarray(event["TIMES"]["value"], float)
    assert times[0].tolist() == [0.0, 0.0, 1.0] and np.all(times[1] < 60.0)
    back = read_trial(out).events
    assert [(e.side, e.kind) for e in back] == [
        ("left", "toe_off"),
        ("right", "foot_contact"),
        ("left", "foot_contact"),
    ]
    assert [e.time_s for e in back] == pytest.approx([0.125, 0.25, 75.5], abs=1e-4)


def test_trc_follows_opensims_layout(pig):
    _, trial, _, prepared = pig
    lines = trc_text(prepared.markers, trial.marker_rate_hz, prepared.gait.axes, "walk.trc").split("\n")
    assert lines[0].split("\t")[:3] == ["PathFileType", "4", "(X/Y/Z)"]
    assert lines[1].split("\t") == [
        "DataRate",
        "CameraRate",
        "NumFrames",
        "NumMarkers",
        "Units",
        "OrigDataRate",
        "OrigDataStartFrame",
        "OrigNumFrames",
    ]
    values = lines[2].split("\t")
    n_frames, n_markers = int(values[2]), int(values[3])
    assert (float(values[0]), n_frames, values[4]) == (100.0, trial.n_frames, "mm")
    names = lines[3].split("\t")
    assert names[:2] == ["Frame#", "Time"] and names[2] == "LASI" and len(names) == 2 + 3 * n_markers - 2
    assert lines[4].split("\t")[2:5] == ["X1", "Y1", "Z1"] and lines[5] == ""
    rows = [line.split("\t") for line in lines[6:] if line]
    assert len(rows) == n_frames and all(len(r) == 2 + 3 * n_markers for r in rows)
    first = np.array([float(v) if v else np.nan for v in rows[100][2:]]).reshape(n_markers, 3)
    heel = first[names[2::3].index("LHEE")]
    lasi = first[0]
    assert lasi[1] > 800 and heel[1] < 300  # Y is up (OpenSim's ground frame)
    progression = np.array([float(r[2]) for r in rows if r[2]])
    assert progression[-1] - progression[0] > 1000  # X is forward: the pelvis walks +X


def test_mot_follows_opensims_layout_and_balances_the_plates(pig):
    _, trial, _, prepared = pig
    text, warnings = mot_text(trial, prepared.gait, "walk_grf.mot")
    lines = text.split("\n")
    assert lines[:6] == [
        "walk_grf.mot",
        "version=1",
        f"nRows={len(lines) - 8}",
        "nColumns=19",
        "inDegrees=yes",
        "endheader",
    ]
    labels = lines[6].split("\t")
    assert labels[0] == "time" and labels[1:4] == [
        "r_ground_force_vx",
        "r_ground_force_vy",
        "r_ground_force_vz",
    ]
    assert "l_ground_force_pz" in labels and labels[-1] == "l_ground_torque_z"
    table = np.array([[float(v) for v in line.split("\t")] for line in lines[7:] if line])
    column = {name: table[:, i] for i, name in enumerate(labels)}
    total_vertical = np.zeros(table.shape[0])  # the plates' load while a foot is on them
    for contact in prepared.gait.contacts:
        plate = next(p for p in prepared.gait.plates if p.index == contact.plate)
        total_vertical[contact.start_index : contact.end_index + 1] += plate.vertical_N[
            contact.start_index : contact.end_index + 1
        ]
    assert column["r_ground_force_vy"] + column["l_ground_force_vy"] == pytest.approx(
        total_vertical, abs=1e-3
    )
    assert 700 < column["r_ground_force_vy"].max() < 1000 and 700 < column["l_ground_force_vy"].max() < 1000
    loaded = column["r_ground_force_vy"] > 50
    assert np.all(np.abs(column["r_ground_force_py"][loaded]) < 0.05)  # COP on the floor, metres
    assert warnings == []


def test_figures_png_and_svg(pig):
    path, _, _, _ = pig
    options = ProcessOptions(static_path=str(real_trial_path("PiG_Calibration3_FF.c3d")))
    png = figure_bytes([str(path)], "png", options, load_normative_set("winter-biomac"), title="PiG")
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 50_000
    svg = figure_bytes([str(path)], "svg", options).decode("utf-8")
    assert svg.lstrip().startswith("<?xml") and "<svg" in svg


def _render(pdf: bytes, folder):
    pdfium = pytest.importorskip("pypdfium2", reason="pypdfium2 (the test extra) renders the PDF to PNG")
    document = pdfium.PdfDocument(pdf)
    pages, texts = [], []
    for index in range(len(document)):
        page = document[index]
        image = page.render(scale=1.5).to_pil()
        image.save(folder / f"page{index + 1}.png")
        pages.append(np.asarray(image.convert("RGB")).astype(int))
        texts.append(page.get_textpage().get_text_range())
    return pages, texts


def _pixels_like(image: np.ndarray, rgb: tuple[int, int, int], tolerance: int = 40) -> int:
    return int((np.abs(image - np.array(rgb)).sum(axis=2) < tolerance).sum())


def test_pdf_summary_pages_text_and_curves(pig, tmp_path):
    _, _, document, _ = pig
    normal = load_normative_set("winter-biomac")
    header = ReportHeader(
        patient="S01",
        visit="pre-op",
        visit_date="2026-03-02",
        visit_notes="before SEMLS",
        trials=("PiG_Motion3_FF.c3d",),
        height_m=1.76,
        mass_kg=74.0,
        generated="test",
    )
    fit = {
        "model": "sum",
        "cost": {"total": 0.5, "terms": {}},
        "summary": {"segment_angle_deg": 1.5},
        "phases": [],
        "warnings": ["the fit's own warning"],
    }
    pdf = clinical_pdf(header, document.clinical, normal, document.warnings, fit)
    assert pdf.startswith(b"%PDF")
    pages, texts = _render(pdf, tmp_path)
    assert len(pages) == 3  # 2 summary pages + the fit appendix
    first = texts[0]
    for expected in (
        "Clinical gait summary",
        "S01",
        "pre-op",
        "2026-03-02",
        "before SEMLS",
        "Cadence",
        "Double support",
        "At a glance",
        "Winter, normal cadence",
        "Knee flexion",
    ):
        assert expected in first, expected
    for warning in document.warnings + document.clinical.warnings:  # every warning, none hidden
        assert warning[:60] in " ".join(first.split()), warning
    assert "Sagittal curves" in texts[1] and "Appendix: model fit" in texts[2]
    assert "the fit's own warning" in texts[2]
    curves = pages[1]
    assert (
        _pixels_like(curves, (214, 39, 40)) > 2000 and _pixels_like(curves, (44, 160, 44)) > 2000
    )  # red L, green R
    assert _pixels_like(pages[0], (214, 39, 40)) < 500  # the first page is text and tables


@pytest.mark.skipif(
    "schwartz2008-free" not in installed_sets(), reason="Schwartz 2008 is read from ../shared"
)
def test_cli_export_and_plot(tmp_path, capsys):
    trial = str(real_trial_path("PiG_Motion3_FF.c3d"))
    assert (
        main(
            [
                "export",
                trial,
                "--format",
                "pdf",
                "-o",
                str(tmp_path / "s.pdf"),
                "--patient",
                "S01",
                "--normal-set",
                "schwartz2008-free",
            ]
        )
        == 0
    )
    assert (tmp_path / "s.pdf").read_bytes().startswith(b"%PDF")
    assert main(["plot", trial, "-o", str(tmp_path / "c.svg")]) == 0
    assert main(["export", trial, "--format", "csv", "-o", str(tmp_path / "nowhere" / "c.csv")]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert main(["plot", trial, "-o", str(tmp_path / "c.jpg")]) == 2
    assert "end it in .png, .svg, .pdf" in capsys.readouterr().err
