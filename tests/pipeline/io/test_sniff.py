"""The one format sniffer: the upload check and processing decide the format the same way."""

from __future__ import annotations

import pytest

from gaitlab.pipeline.errors import UnsupportedFile
from gaitlab.pipeline.io.read import check_trial_file, trial_format
from gaitlab.pipeline.io.sniff import SNIFF_BYTES, sniff

from data_paths import real_trial_path


@pytest.mark.parametrize("name", ["walk.c3d", "PiG_Motion3_FF.c3d", "PlugInC3D.c3d"])
def test_real_c3d_files_are_c3d(name):
    path = real_trial_path(name)
    assert sniff(path.read_bytes()[:SNIFF_BYTES]) == "c3d"
    assert check_trial_file(path) == trial_format(path) == "c3d"


@pytest.mark.parametrize(
    "head, expected",
    [
        (b"Trajectories,,,,\n100,,,\n", "vicon-csv"),
        ("\ufeffDevices\r\n1000\r\n".encode(), "vicon-csv"),
        (b"\n\nModel Outputs\n", "vicon-csv"),
        (b"Frame,Sub Frame,X\n", None),
        (b"Trajectories,100\n", None),
        (b"APPLES AND PEARS\n" * 40, None),  # byte 2 is 'P' = 0x50, but text
        (b"Trajectories\x00\n", None),
    ],
)
def test_sniff(head, expected):
    assert sniff(head) == expected


def test_upload_check_and_processing_refuse_the_same_files(tmp_path):
    good = real_trial_path("PiG_Calibration3_FF.c3d").read_bytes()
    for name, data, match in (
        ("empty.c3d", b"", "empty"),
        ("text.c3d", b"hello\x1b[2J world\n", "neither a C3D"),
        ("cut.c3d", good[: len(good) - 700], "truncated"),
    ):
        path = tmp_path / name
        path.write_bytes(data)
        with pytest.raises(UnsupportedFile, match=match) as info:
            check_trial_file(path, "the upload")
        assert "\x1b" not in str(info.value)
        if name != "cut.c3d":
            with pytest.raises(UnsupportedFile, match=match):
                trial_format(path)


def test_upload_check_refuses_a_huge_csv_line_at_once(tmp_path):
    import time

    path = tmp_path / "wide.csv"
    path.write_text("Trajectories\n100\n" + "," * 1_000_000 + "\n")
    start = time.monotonic()
    with pytest.raises(UnsupportedFile, match=r"the upload line 3 has .* more than the"):
        check_trial_file(path, "the upload")
    assert time.monotonic() - start < 1.0
