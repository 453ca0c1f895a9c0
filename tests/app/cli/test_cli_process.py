"""`gaitlab process` / `demo` / `bench` through the real CLI: bad input is one line, never a traceback."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[3]
TIMEOUT_S = 120


def real_trial_path(name: str) -> Path:
    """tests/data, else ../shared/data/real; skip when neither has it (as the root conftest)."""
    for folder in (REPO / "tests" / "data", REPO.parent / "shared" / "data" / "real"):
        if (folder / name).exists():
            return folder / name
    pytest.skip(f"{name} is not shipped in tests/data and ../shared/data/real is absent")


def gaitlab(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "gaitlab.app", *map(str, args)],
        cwd=REPO,
        text=True,
        capture_output=True,
        timeout=TIMEOUT_S,
        check=False,
    )


def assert_one_line_error(result: subprocess.CompletedProcess, *words: str) -> None:
    assert result.returncode != 0
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("gaitlab: error: ") and "Traceback" not in result.stderr
    assert "internal error" not in lines[0], lines[0]
    for word in words:
        assert word in lines[0], lines[0]
    assert result.stdout == ""


@pytest.fixture(scope="module")
def csv_walk(tmp_path_factory):
    """walk.c3d as a Nexus CSV (the IO engineer's writer), as text."""
    from gaitlab.pipeline.io.nexus_csv import write_nexus_csv
    from gaitlab.pipeline.io.read import read_trial

    path = tmp_path_factory.mktemp("csv") / "walk.csv"
    write_nexus_csv(read_trial(real_trial_path("walk.c3d")), path)
    return path.read_text()


def test_missing_file(tmp_path):
    assert_one_line_error(gaitlab("process", tmp_path / "nope.c3d"), "does not exist")


def test_empty_file(tmp_path):
    (tmp_path / "empty.c3d").write_bytes(b"")
    assert_one_line_error(gaitlab("process", tmp_path / "empty.c3d"), "empty")


def test_random_bytes(tmp_path):
    import random

    (tmp_path / "noise.c3d").write_bytes(random.Random(7).randbytes(6000))
    assert_one_line_error(gaitlab("process", tmp_path / "noise.c3d"))


def test_truncated_c3d(tmp_path):
    data = real_trial_path("walk.c3d").read_bytes()
    (tmp_path / "cut.c3d").write_bytes(data[: len(data) // 3])
    assert_one_line_error(gaitlab("process", tmp_path / "cut.c3d"))


def test_csv_without_its_trajectories_section(tmp_path, csv_walk):
    devices_only = csv_walk.split("\nTrajectories\n")[0] + "\n"
    (tmp_path / "devices.csv").write_text(devices_only)
    assert_one_line_error(gaitlab("process", tmp_path / "devices.csv"))


def test_trial_without_pelvis_markers(tmp_path, csv_walk):
    renamed = csv_walk
    for label in ("LASI", "RASI", "LPSI", "RPSI"):
        renamed = renamed.replace(f"Subject:{label},", f"Subject:X{label.lower()},")
    (tmp_path / "nopelvis.csv").write_text(renamed)
    assert_one_line_error(gaitlab("process", tmp_path / "nopelvis.csv"), "ASI")


@pytest.mark.parametrize("text", ["{not json", "[1, 2]", '{"LASI": 3}'])
def test_bad_marker_map(tmp_path, text):
    (tmp_path / "map.json").write_text(text)
    result = gaitlab("process", real_trial_path("walk.c3d"), "--markers", tmp_path / "map.json")
    assert_one_line_error(result, "marker map")


def test_marker_map_naming_an_absent_label(tmp_path):
    (tmp_path / "map.json").write_text('{"LASI": "NO_SUCH_MARKER"}')
    result = gaitlab("process", real_trial_path("walk.c3d"), "--markers", tmp_path / "map.json")
    assert_one_line_error(result, "NO_SUCH_MARKER")


def test_missing_static(tmp_path):
    result = gaitlab("process", real_trial_path("walk.c3d"), "--static", tmp_path / "static.c3d")
    assert_one_line_error(result, "static")


def test_output_into_a_missing_folder(tmp_path):
    result = gaitlab("process", real_trial_path("walk.c3d"), "-o", tmp_path / "no" / "out.json")
    assert_one_line_error(result, "does not exist")


def test_process_writes_the_document_to_stdout_and_to_a_file(tmp_path):
    out = tmp_path / "walk.json"
    result = gaitlab("process", real_trial_path("walk.c3d"), "-o", out)
    assert result.returncode == 0 and result.stdout == "", result.stderr
    document = json.loads(out.read_text())
    assert document["schema"] == "gaitlab.trial.v1" and document["cycle"]["lead_side"] == "left"
    assert document["code_version"]
    printed = gaitlab("process", real_trial_path("walk.c3d"))
    assert printed.returncode == 0
    assert json.loads(printed.stdout)["cycle"] == document["cycle"]


def test_process_takes_the_subjects_height_and_mass():
    result = gaitlab("process", real_trial_path("walk.c3d"), "--height-m", "1.64", "--mass-kg", "80")
    assert result.returncode == 0, result.stderr
    document = json.loads(result.stdout)
    assert document["body_weight"]["source"] == "subject"
    assert document["body_weight"]["newton"] == pytest.approx(80.0 * 9.81)
    assert any("80.0 kg" in w and "73.4 kg ignored" in w for w in document["warnings"])


@pytest.mark.parametrize(
    "args, words",
    [
        (("--height-m", "1640"), "height 1.64e+06 mm (1640 m) is not plausible"),
        (("--mass-kg", "-5"), "mass -5 kg is not plausible"),
        (("--mass-kg", "heavy"), "invalid float value"),
    ],
)
def test_implausible_height_or_mass_is_one_line(args, words):
    assert_one_line_error(gaitlab("process", real_trial_path("walk.c3d"), *args), words)


def test_demo_prints_the_summary():
    result = gaitlab("demo")
    assert result.returncode == 0, result.stderr
    for words in (
        "lab axes  up +z, walking +y",
        "plate 1: left",
        "clean",
        "cycle     lead right",
        "speed",
        "cadence",
        "pelvis    width",
    ):
        assert words in result.stdout


def test_bench_rejects_an_unknown_benchmark():
    assert_one_line_error(gaitlab("bench", "no_such_bench"), "available")


def test_bench_process_figures_have_their_baseline(monkeypatch):
    """One repeat only (a benchmark is a command, not a timed assertion): the figures' shape."""
    from gaitlab.app.benchmarks import FIGURE_KEYS, available
    from gaitlab.app.benchmarks import process as bench

    real_trial_path("walk.c3d")
    monkeypatch.setattr(bench, "REPEATS", 1)
    assert "process" in available()
    figures = bench.run()
    assert len(figures) == 2
    for figure in figures:
        assert set(FIGURE_KEYS) <= set(figure) and figure["unit"] == "s"
        assert figure["value"] > 0 and figure["baseline_value"] > 0
        assert figure["ratio"] == pytest.approx(figure["value"] / figure["baseline_value"], rel=0.01)


def test_usage_mistakes_are_one_line_too():
    assert_one_line_error(
        gaitlab("process", real_trial_path("walk.c3d"), "--hip-method", "bell"), "invalid choice"
    )
    assert_one_line_error(gaitlab("process"), "TRIAL")
