"""Vicon Nexus CSV grammar: reading Nexus-style exports, units, gaps, and malformed sections."""

from __future__ import annotations

import numpy as np
import pytest

from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.io.nexus_csv import read_nexus_csv
from gaitlab.pipeline.io.read import read_trial
from gaitlab.pipeline.io.sniff import looks_like_nexus_csv

PAD = "," * 12  # Nexus pads every line to the widest section with commas

NEXUS_EXPORT = f"""Devices{PAD}
300{PAD}
,,Imported AMTI OR6 Series Force Plate #1 - Force,,,Imported AMTI OR6 Series Force Plate #1 - Moment,,,Imported AMTI OR6 Series Force Plate #1 - CoP,,,EMG2000 - Voltage,{PAD}
Frame,Sub Frame,Fx,Fy,Fz,Mx,My,Mz,Cx,Cy,Cz,VL,RF{PAD}
,,N,N,N,N.mm,N.mm,N.mm,mm,mm,mm,V,V{PAD}
11,0,1,2,-700,10,20,30,232,254,0,0.001,0.002{PAD}
11,1,1.5,2,-701,10,20,30,233,254,0,0.001,0.002{PAD}
11,2,2,2,-702,10,20,30,234,254,0,0.001,0.002{PAD}
12,0,2.5,2,-703,10,20,30,235,254,0,0.001,0.002{PAD}
12,1,3,2,-704,10,20,30,236,254,0,0.001,0.002{PAD}
12,2,3.5,2,-705,10,20,30,237,254,0,0.001,0.002{PAD}
{PAD}
Trajectories{PAD}
100{PAD}
,,Angelica:HV,,,Angelica:LASI,,{PAD}
Frame,Sub Frame,X,Y,Z,X,Y,Z{PAD}
,,mm,mm,mm,mm,mm,mm{PAD}
11,,209.331,1219.74,1780.67,,,{PAD}
12,,209.475,1219.82,1780.88,167.652,1280.88,1664.62{PAD}
{PAD}
Events
Subject,Context,Name,Time (s),Description
Angelica,Left,Foot Strike,0.12,The instant the heel strikes the ground
Angelica,General,Event,0.13,
Angelica,Right,Foot Off,0.105,
"""


@pytest.fixture
def nexus_file(tmp_path):
    path = tmp_path / "export.csv"
    path.write_text(NEXUS_EXPORT)
    return path


def test_reads_a_nexus_style_export(nexus_file):
    trial = read_trial(nexus_file)
    assert trial.source_format == "vicon-csv"
    assert (trial.marker_rate_hz, trial.analog_rate_hz) == (100.0, 300.0)
    assert trial.marker_labels == ("Angelica:HV", "Angelica:LASI")  # prefix kept as written
    assert trial.marker_descriptions == ("", "")
    assert trial.markers_mm.shape == (2, 2, 3)
    assert trial.markers_mm[1, 1].tolist() == [167.652, 1280.88, 1664.62]


def test_empty_fields_are_gaps(nexus_file):
    trial = read_nexus_csv(nexus_file)
    assert np.isnan(trial.markers_mm[0, 1]).all()
    assert not np.isnan(trial.markers_mm[1]).any()


def test_plate_triplets_are_grouped_and_other_devices_ignored(nexus_file):
    (plate,) = read_nexus_csv(nexus_file).plates
    assert plate.index == 1 and plate.force_N.shape == (6, 3)  # 2 frames × 3 sub-frames
    assert plate.force_N[:, 0].tolist() == [1, 1.5, 2, 2.5, 3, 3.5]
    assert plate.moment_Nmm[0].tolist() == [10, 20, 30]
    assert plate.cop_mm[5].tolist() == [237, 254, 0]
    assert plate.corners_mm is None and plate.centre_mm is None
    assert np.isnan(plate.free_moment_Nmm).all()


def test_event_times_count_from_the_first_frame(nexus_file):
    # first trajectory frame is 11 at 100 Hz: absolute times minus (11 - 1)/100 = 0.1 s
    events = read_nexus_csv(nexus_file).events
    assert [(e.side, e.kind) for e in events] == [("right", "toe_off"), ("left", "foot_contact")]
    assert [e.time_s for e in events] == pytest.approx([0.005, 0.02])


def test_metre_and_newton_metre_units_are_converted(tmp_path):
    text = NEXUS_EXPORT.replace(",,mm,mm,mm,mm,mm,mm", ",,m,m,m,m,m,m").replace(
        "N.mm,N.mm,N.mm,mm,mm,mm", "N.m,N.m,N.m,m,m,m"
    )
    path = tmp_path / "metres.csv"
    path.write_text(text)
    trial = read_nexus_csv(path)
    assert trial.markers_mm[1, 1] == pytest.approx([167652, 1280880, 1664620])
    assert trial.plates[0].moment_Nmm[0] == pytest.approx([10000, 20000, 30000])
    assert trial.plates[0].cop_mm[0] == pytest.approx([232000, 254000, 0])


def test_detection_needs_a_section_title_first():
    assert looks_like_nexus_csv(b"\n\nTrajectories,,,\n100\n")
    assert looks_like_nexus_csv("\ufeffDevices\n".encode("utf-8"))
    assert not looks_like_nexus_csv(b"Frame,Sub Frame,X\n")
    assert not looks_like_nexus_csv(b"Trajectories,100\n")


def _write(tmp_path, text: str):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    return path


def _error(path, match: str):
    with pytest.raises(GaitlabError, match=match) as info:
        read_trial(path)
    assert "\n" not in str(info.value)


def test_missing_trajectories_section(tmp_path):
    devices_only = NEXUS_EXPORT.split("Trajectories")[0]
    _error(_write(tmp_path, devices_only), "no Trajectories section")


def test_section_with_a_short_header(tmp_path):
    _error(_write(tmp_path, "Trajectories\n100\n,,S:A,,\n"), "header lines")


def test_rate_that_is_not_a_number(tmp_path):
    _error(_write(tmp_path, NEXUS_EXPORT.replace("100" + PAD, "fast" + PAD)), "rate 'fast'")


def test_value_that_is_not_a_number_names_the_line(tmp_path):
    text = NEXUS_EXPORT.replace("12,,209.475", "12,,20x.475")
    _error(_write(tmp_path, text), r"line 19: '20x.475'")


def test_unknown_section_title(tmp_path):
    text = NEXUS_EXPORT.replace("Events\n", "Bananas\n")
    _error(_write(tmp_path, text), "expected a Nexus section title")


def test_unknown_length_unit(tmp_path):
    text = NEXUS_EXPORT.replace(",,mm,mm,mm,mm,mm,mm", ",,in,in,in,in,in,in")
    _error(_write(tmp_path, text), "unit 'in'")


def test_plate_without_cop_columns_is_skipped_with_a_note(tmp_path):
    text = NEXUS_EXPORT.replace("Force Plate #1 - CoP", "Force Plate #1 - Other")
    trial = read_trial(_write(tmp_path, text))
    assert trial.plates == ()
    assert any("force plate #1 skipped: it lacks its cop columns" in w for w in trial.warnings)


def test_trajectory_without_xyz_columns_is_skipped_with_a_note(tmp_path):
    text = NEXUS_EXPORT.replace("Frame,Sub Frame,X,Y,Z,X,Y,Z", "Frame,Sub Frame,X,Y,Z,A,B,C")
    trial = read_trial(_write(tmp_path, text))
    assert trial.marker_labels == ("Angelica:HV",)
    assert any("components A B C" in w for w in trial.warnings)
    only_other = NEXUS_EXPORT.replace("Frame,Sub Frame,X,Y,Z,X,Y,Z", "Frame,Sub Frame,A,B,C,A,B,C")
    _error(_write(tmp_path, only_other), "names no markers with X, Y, Z columns")


def test_control_characters_from_a_cell_are_escaped_in_the_error(tmp_path):
    """Fuzz defect (a): an escape sequence in a cell reached the user's terminal raw."""
    text = NEXUS_EXPORT.replace("12,,209.475", "12,,\x1b[2J\x1b]0;pwned\x07\u202e")
    path = _write(tmp_path, text)
    with pytest.raises(GaitlabError) as info:
        read_trial(path)
    message = str(info.value)
    assert message.isprintable() and "pwned" in message  # the cell is named, made safe


def test_control_characters_in_any_message_are_escaped(tmp_path):
    """…and whatever else a message quotes (here the file's own name) is escaped, not removed."""
    path = tmp_path / "trial\x1b[2J\u202e.csv"
    path.write_text("Trajectories\n")
    with pytest.raises(GaitlabError) as info:
        read_trial(path)
    message = str(info.value)
    assert message.isprintable() and "trial\\x1b[2J\\u202e.csv" in message


@pytest.mark.parametrize("line", [",".join(["1"] * 1_000_000), "1" * 2_000_000])
def test_a_huge_line_is_refused_at_once(tmp_path, line):
    """Fuzz defect (b): a line of 10^6 columns ran out of memory after 20 s."""
    import time

    path = _write(tmp_path, NEXUS_EXPORT.replace("12,,209.475", line + ",209.475"))
    start = time.monotonic()
    _error(path, "more than the")
    assert time.monotonic() - start < 1.0


def test_a_huge_section_is_refused_at_once(tmp_path, monkeypatch):
    from gaitlab.pipeline.io import nexus_sections

    monkeypatch.setattr(nexus_sections, "MAX_SECTION_CELLS", 10)
    _error(_write(tmp_path, NEXUS_EXPORT), "more than gaitlab reads")


def test_trajectories_without_rows(tmp_path):
    _error(
        _write(tmp_path, "Trajectories\n100\n,,S:A,,\nFrame,Sub Frame,X,Y,Z\n,,mm,mm,mm\n"), "no data rows"
    )


def test_random_edits_give_a_trial_or_a_clean_error(tmp_path):
    import random

    from gaitlab.pipeline.io.trial import Trial

    rng = random.Random(3)
    for k in range(150):
        lines = NEXUS_EXPORT.splitlines()
        if rng.random() < 0.4:
            del lines[rng.randrange(len(lines))]
        text = "\n".join(lines)
        for _ in range(rng.randrange(1, 4)):
            at = rng.randrange(len(text))
            text = text[:at] + rng.choice(",\n x1.-#:") + text[at + 1 :]
        path = tmp_path / f"edit{k}.csv"
        path.write_text(text)
        try:
            assert isinstance(read_trial(path), Trial)
        except GaitlabError as error:
            assert "\n" not in str(error)
