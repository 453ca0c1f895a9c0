"""`gaitlab check-files DIR [--json]`: one line per file and a summary, on real trials."""

from __future__ import annotations

import json

import pytest
from nexus_exports import write_nexus2_export

from gaitlab.app.cli.main import main
from gaitlab.pipeline.io.read import read_trial

from data_paths import real_trial_path


@pytest.fixture(scope="module")
def lab_folder(tmp_path_factory):
    folder = tmp_path_factory.mktemp("lab")
    (folder / "2019").mkdir()
    for name in ("PiG_Motion3_FF.c3d", "PlugInC3D.c3d"):
        (folder / name).symlink_to(real_trial_path(name))
    write_nexus2_export(read_trial(real_trial_path("PiG_Motion3_FF.c3d")), folder / "2019" / "pig_export.csv")
    (folder / "broken\x1b[2J.c3d").write_bytes(b"not a c3d at all\n")
    (folder / "session.enf").write_text("[NODEINFORMATION]\nTYPE=TRIAL\n")
    return folder


def test_one_line_per_file_and_a_summary(lab_folder, capsys):
    assert main(["check-files", str(lab_folder)]) == 1  # one file failed
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 5
    by_name = {line.split(":")[0].split(maxsplit=1)[1]: line for line in lines[:-1]}
    pig = by_name["PiG_Motion3_FF.c3d"]
    assert pig.startswith("OK ") and "Plug-in Gait; 3 plate(s) (type 2); contacts 3 (3 clean)" in pig
    assert "half cycle right" in pig
    assert by_name["2019/pig_export.csv"].startswith("OK ")
    assert "3 plate(s) (type ?)" in by_name["2019/pig_export.csv"]  # CSV: no plate type
    broken = by_name["broken\\x1b[2J.c3d"]  # escaped, not raw
    assert broken.startswith("FAIL") and "neither a C3D file nor a Vicon Nexus CSV" in broken
    assert "\x1b" not in "".join(lines)
    assert lines[-1] == (
        "4 trial file(s): 3 processed (3 with a half cycle), 1 failed; "
        "1 other file(s) skipped (not C3D or Nexus CSV)"
    )


def test_json_document(lab_folder, capsys):
    assert main(["check-files", str(lab_folder), "--json"]) == 1
    document = json.loads(capsys.readouterr().out)
    assert document["schema"] == "gaitlab.check-files.v1"
    assert document["summary"] == {
        "files": 4,
        "processed": 3,
        "failed": 1,
        "internal_errors": 0,
        "with_half_cycle": 3,
        "skipped_not_trial_files": 1,
    }
    plug_in = next(f for f in document["files"] if f["path"].endswith("PlugInC3D.c3d"))
    assert plug_in["plates"] == [{"index": 1, "type": 2}, {"index": 2, "type": 2}]
    assert plug_in["convention"] == "Plug-in Gait" and plug_in["half_cycle"]["lead_side"] == "left"


def test_not_a_folder_is_a_one_line_error(tmp_path, capsys):
    assert main(["check-files", str(tmp_path / "nowhere")]) == 2
    assert capsys.readouterr().err.startswith("gaitlab: error: ")
