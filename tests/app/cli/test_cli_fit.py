"""`gaitlab fit` end to end: JSON out, relative paths, one-line errors with exit 2."""

from __future__ import annotations

import json

from gaitlab.app.cli.main import main
from tests.conftest import real_trial_path


def test_fit_writes_a_fit_document_with_relative_paths(tmp_path, capsys):
    motion, static = real_trial_path("PiG_Motion3_FF.c3d"), real_trial_path("PiG_Calibration3_FF.c3d")
    (tmp_path / "m.c3d").symlink_to(motion)
    (tmp_path / "s.c3d").symlink_to(static)
    subject = {
        "schema": "gaitlab.subject.v1",
        "id": "pig",
        "height_m": 1.76,
        "mass_kg": 74.0,
        "static": "s.c3d",
        "trials": ["m.c3d"],
    }
    (tmp_path / "subject.json").write_text(json.dumps(subject))
    out = tmp_path / "fit.json"
    assert main(["fit", str(tmp_path / "subject.json"), "-o", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert doc["schema"] == "gaitlab.fit.v1" and doc["subject_id"] == "pig"
    assert "%" in capsys.readouterr().err  # progress on stderr
    assert doc["moment_prior"]["id_ridge_applied"] == ["ds", "ss"]  # default: moments tracked
    out_predicted = tmp_path / "predicted.json"
    assert (
        main(["fit", str(tmp_path / "subject.json"), "--moments", "predicted", "-o", str(out_predicted)]) == 0
    )
    predicted = json.loads(out_predicted.read_text())
    assert predicted["moment_prior"]["id_ridge_applied"] == []
    assert predicted["summary"]["moment_Nm"] != doc["summary"]["moment_Nm"]


def test_missing_file_and_bad_documents_are_one_line_errors(tmp_path, capsys):
    assert main(["fit", str(tmp_path / "nope.json")]) == 2
    (tmp_path / "bad.json").write_text("{not json")
    assert main(["fit", str(tmp_path / "bad.json")]) == 2
    (tmp_path / "list.json").write_text("[]")
    assert main(["fit", str(tmp_path / "list.json")]) == 2
    (tmp_path / "nomass.json").write_text(
        json.dumps({"schema": "gaitlab.subject.v1", "id": "x", "height_m": 1.7, "trials": ["a.c3d"]})
    )
    assert main(["fit", str(tmp_path / "nomass.json")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert all(line.startswith("gaitlab: error: ") for line in err)
    assert "Traceback" not in "\n".join(err)
