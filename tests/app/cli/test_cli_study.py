"""`gaitlab study` on a real 3-subject slice (tests/data/cohort, MIT) plus a subject that cannot be
fitted: Ctrl-C (a real SIGINT) part way leaves only whole documents, the second run resumes without
redoing them, the failing subject is named with its reason and the others are fitted, and the
cohort report (Tables 6.1–6.3, 6.5, Figures 6.15–6.17) is written as JSON, CSV and HTML."""

from __future__ import annotations

import csv
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from scipy import stats

from gaitlab.app.cli.main import main
from gaitlab.app.study.manifest import read_manifest
from gaitlab.app.study.store import write_atomic
from gaitlab.pipeline.errors import GaitlabError

COHORT = Path(__file__).resolve().parents[2] / "data" / "cohort"
MANIFEST = COHORT / "manifest.csv"


def _documents(study: Path, folder: str = "") -> list[Path]:
    return sorted(p for p in (study / folder).rglob("*.json") if not p.name.startswith("."))


@pytest.fixture(scope="module")
def interrupted(tmp_path_factory):
    """The study run as a user runs it, interrupted with SIGINT once its first fit is written."""
    study = tmp_path_factory.mktemp("study") / "slice"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "gaitlab.app.cli.main",
            "study",
            str(MANIFEST),
            "-o",
            str(study),
            "--jobs",
            "2",
        ],
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    deadline = time.monotonic() + 600
    while not (study / "fits").is_dir() or not _documents(study, "fits"):
        assert proc.poll() is None and time.monotonic() < deadline, proc.stderr.read()
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    first = {p.name: p.stat().st_mtime_ns for p in _documents(study, "fits")}
    return study, proc.returncode, err, first


def test_ctrl_c_leaves_whole_documents_only(interrupted):
    study, code, err, first = interrupted
    assert code == 130, err
    assert "Run the same command again to resume" in err
    assert 1 <= len(first) < 3
    assert not list(study.rglob(".tmp-*"))  # no half-written file, even a hidden one
    for path in _documents(study):
        json.loads(path.read_text())  # every document is whole


@pytest.fixture(scope="module")
def resumed(interrupted, tmp_path_factory):
    study, _, _, first = interrupted
    out = tmp_path_factory.mktemp("out") / "stderr.txt"
    with open(out, "w") as handle:
        saved, sys.stderr = sys.stderr, handle
        try:
            code = main(["study", str(MANIFEST), "-o", str(study), "--jobs", "2"])
        finally:
            sys.stderr = saved
    return study, code, out.read_text(), first


def test_the_second_run_resumes_without_redoing_finished_fits(resumed):
    study, code, err, first = resumed
    assert code == 1, err  # BADTRIAL failed: exit 1
    assert f"{len(first)} already done" in err
    for name, mtime in first.items():  # not rewritten
        assert (study / "fits" / name).stat().st_mtime_ns == mtime
    assert len(list((study / "fits").glob("*.sum.*.json"))) == 3


def test_the_failing_subject_is_named_with_its_reason_and_the_others_fitted(resumed):
    study, _, err, _ = resumed
    assert "BADTRIAL failed: the fit trial has no usable half cycle" in err
    report = json.loads((study / "report" / "sum" / "cohort.json").read_text())
    assert list(report["failures"]) == ["BADTRIAL"]
    assert [r["subject_id"] for r in report["table_6_1"]] == ["HC033A", "HC036A", "HC039A"]
    failure = json.loads((study / "failures" / "BADTRIAL.sum.json").read_text())
    assert failure["kind"] == "user" and failure["traceback"] is None


def test_the_cohort_report_has_tables_6_1_to_6_5_and_figures(resumed):
    study, _, _, _ = resumed
    folder = study / "report" / "sum"
    report = json.loads((folder / "cohort.json").read_text())
    fits = [json.loads(p.read_text()) for p in sorted((study / "fits").glob("*.json"))]
    angles = [f["summary"]["segment_angle_deg"] for f in fits]
    assert report["table_6_1_means"]["segment_angle_deg"] == pytest.approx(sum(angles) / 3)
    heights = [1.605, 1.34, 1.59]  # the manifest's, in subject order
    row = next(
        r
        for r in report["table_6_5"]
        if (r["error"], r["characteristic"]) == ("segment_angle_deg", "height_m")
    )
    assert row["pearson_p"] == pytest.approx(stats.pearsonr(heights, angles)[1])
    assert len(report["table_6_5"]) == 12 and len(report["table_6_3"]) == 3
    rows = list(csv.DictReader((folder / "table_6_1.csv").read_text().splitlines()))
    assert [r["subject_id"] for r in rows] == ["HC033A", "HC036A", "HC039A", "mean"]
    page = (folder / "index.html").read_text()
    assert "Table 6.1" in page and "Table 6.5" in page and "BADTRIAL" in page
    # the Sum model's default pulls the moments toward the trial's inverse dynamics: the page says so
    pulled = [f["subject_id"] for f in fits if f["moment_prior"]["id_ridge_applied"]]
    assert report["moments_tracked"] == pulled and pulled
    assert f"{len(pulled)} of 3 fits pulled their moment" in page
    assert page.count("<svg") == 3 and "<script" not in page and "http" not in page.split("xmlns")[0]
    for number in ("6_15", "6_16", "6_17"):
        assert (folder / f"figure_{number}.svg").read_text().count("<circle") == 3 * 4


def test_moments_predicted_is_its_own_study_of_unpulled_fits(resumed, tmp_path, capsys):
    """`--moments predicted`: the fits are new documents (their key has the setting), none pulled
    toward the trial's moments, and the report no longer says the moments were tracked."""
    study = tmp_path / "copy"
    shutil.copytree(resumed[0], study)
    tracked = {p.name for p in (study / "fits").glob("*.sum.*.json")}
    saved, sys.stderr = sys.stderr, open(os.devnull, "w")  # noqa: SIM115 — closed below
    try:
        code = main(["study", str(MANIFEST), "-o", str(study), "--jobs", "2", "--moments", "predicted"])
    finally:
        sys.stderr.close()
        sys.stderr = saved
    assert code == 1  # BADTRIAL still fails
    fits = {p.name: json.loads(p.read_text()) for p in (study / "fits").glob("*.sum.*.json")}
    new = {name: doc for name, doc in fits.items() if name not in tracked}
    assert len(tracked) == 3 and len(new) == 3
    assert all(doc["moment_prior"]["id_ridge_applied"] == [] for doc in new.values())
    assert all(fits[name]["moment_prior"]["id_ridge_applied"] for name in tracked)
    report = json.loads((study / "report" / "sum" / "cohort.json").read_text())
    assert (
        report["moments_tracked"] == []
        and "pulled their moment" not in (study / "report" / "sum" / "index.html").read_text()
    )
    remote = ["study", str(MANIFEST), "-o", str(study), "--url", "http://127.0.0.1:9"]
    assert main([*remote, "--moments", "predicted"]) == 2
    assert "not available through a service" in capsys.readouterr().err


def test_manifest_forms_and_mistakes(tmp_path):
    subjects = read_manifest(MANIFEST)
    assert [s.id for s in subjects] == ["HC033A", "HC036A", "HC039A", "BADTRIAL"]
    assert subjects[0].static == str(COHORT / "HC033A01.c3d") and subjects[0].trials == [
        str(COHORT / "HC033A10.c3d")
    ]
    as_json = tmp_path / "m.json"
    as_json.write_text(
        json.dumps(
            {
                "subjects": [
                    {
                        "schema": "gaitlab.subject.v1",
                        "id": "A1",
                        "height_m": 1.6,
                        "mass_kg": 50,
                        "trials": [str(COHORT / "HC033A10.c3d")],
                    }
                ]
            }
        )
    )
    assert read_manifest(as_json)[0].trials == [str(COHORT / "HC033A10.c3d")]
    folder = tmp_path / "folder" / "A2"
    folder.mkdir(parents=True)
    (folder / "subject.json").write_text(
        json.dumps(
            {"schema": "gaitlab.subject.v1", "id": "A2", "height_m": 1.5, "mass_kg": 40, "static": "s.c3d"}
        )
    )
    (folder / "s.c3d").write_bytes(b"x")
    (folder / "w2.c3d").write_bytes(b"x")
    (folder / "w1.c3d").write_bytes(b"x")
    assert read_manifest(tmp_path / "folder")[0].trials == [str(folder / "w1.c3d"), str(folder / "w2.c3d")]
    bad = tmp_path / "bad.csv"
    for text, message in (
        ("subject,height_m\nA,1.5\n", "needs the columns"),
        ("subject,height_m,mass_kg,trial\nA,1.5,40,a.c3d\nA,1.5,40,b.c3d\n", "listed twice"),
        ("subject,height_m,mass_kg,trial\nA,tall,40,a.c3d\n", "line 2: subject document: height_m"),
    ):
        bad.write_text(text)
        with pytest.raises(GaitlabError, match=message):
            read_manifest(bad)


def test_a_bad_manifest_is_one_line_and_exit_2(tmp_path, capsys):
    assert main(["study", str(tmp_path / "missing.csv"), "-o", str(tmp_path / "s")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("gaitlab: error: manifest") and err.count("\n") == 1


def test_an_atomic_write_that_fails_leaves_nothing(tmp_path, monkeypatch):
    target = tmp_path / "doc.json"
    write_atomic(target, "{}")

    def boom(*args):
        raise KeyboardInterrupt

    monkeypatch.setattr(os, "replace", boom)
    with pytest.raises(KeyboardInterrupt):
        write_atomic(target, '{"new": 1}')
    assert target.read_text() == "{}" and [p.name for p in tmp_path.iterdir()] == ["doc.json"]
