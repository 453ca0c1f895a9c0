"""Bad input: read_trial raises one clear GaitlabError — never a traceback, a hang or a dead parent."""

from __future__ import annotations

import os
import random

import numpy as np
import pytest

from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.io import c3d_guard
from gaitlab.pipeline.io.c3d_reader import read_c3d_raw
from gaitlab.pipeline.io.read import read_trial
from gaitlab.pipeline.io.trial import Trial
from gaitlab.pipeline.isolation import run_isolated

from data_paths import real_trial_path

SMALL_C3D = "PiG_Calibration3_FF.c3d"  # 105 kB, ezc3d reads it in ~5 ms


def _one_line_error(path, match: str) -> str:
    with pytest.raises(GaitlabError, match=match) as info:
        read_trial(path, timeout_s=10)
    message = str(info.value)
    assert "\n" not in message and len(message) < 400
    return message


def _mutated(tmp_path, name: str, changes: dict[int, int], stem: str = "mutated"):
    data = bytearray(real_trial_path(name).read_bytes())
    for offset, value in changes.items():
        data[offset] = value
    path = tmp_path / f"{stem}.c3d"
    path.write_bytes(bytes(data))
    return path


def test_missing_file_and_directory(tmp_path):
    _one_line_error(tmp_path / "nope.c3d", "does not exist")
    _one_line_error(tmp_path, "is a directory")


@pytest.mark.parametrize("content", [b"", b"   \n\n  \n"])
def test_empty_file(tmp_path, content):
    path = tmp_path / "empty.c3d"
    path.write_bytes(content)
    _one_line_error(path, "is empty")


def test_random_bytes(tmp_path):
    path = tmp_path / "noise.c3d"
    path.write_bytes(np.random.default_rng(0).integers(0, 256, 5000, dtype=np.uint8).tobytes())
    _one_line_error(path, "neither a C3D file nor a Vicon Nexus CSV export")


def test_text_that_is_not_a_nexus_export(tmp_path):
    path = tmp_path / "notes.csv"
    path.write_text("time,fx,fy\n0,1,2\n")
    message = _one_line_error(path, "neither a C3D file nor a Vicon Nexus CSV export")
    assert "time,fx,fy" in message


def test_format_is_detected_from_content_not_name(tmp_path):
    path = tmp_path / "trial.csv"  # a C3D with a misleading name
    path.write_bytes(real_trial_path(SMALL_C3D).read_bytes())
    assert read_trial(path).source_format == "c3d"


@pytest.mark.parametrize("size", [2, 300, 512, 1000, 3000, 10_000, 60_000])
def test_truncated_c3d(tmp_path, size):
    data = real_trial_path(SMALL_C3D).read_bytes()[:size]
    path = tmp_path / "truncated.c3d"
    path.write_bytes(data)
    with pytest.raises(GaitlabError) as info:
        read_trial(path, timeout_s=10)
    assert "\n" not in str(info.value)


def test_truncated_data_section_names_the_sizes(tmp_path):
    data = real_trial_path(SMALL_C3D).read_bytes()
    path = tmp_path / "truncated.c3d"
    path.write_bytes(data[:-5000])
    _one_line_error(path, "truncated")


def _first_parameter_record(data: bytes, name: bytes) -> int:
    """Byte offset of the first parameter record whose name is `name` (e.g. b'LABELS')."""
    at = data.find(name, (data[0] - 1) * 512)
    while data[at - 2] != len(name) or data[at - 1] >= 128:  # name length, group id > 0
        at = data.find(name, at + 1)
    return at - 2


def test_corrupted_dimension_is_refused_before_ezc3d(tmp_path):
    data = real_trial_path(SMALL_C3D).read_bytes()
    record = _first_parameter_record(data, b"LABELS")
    dims_at = record + 2 + len(b"LABELS") + 2 + 2  # name, next offset, type, n_dims → dim 1
    path = _mutated(tmp_path, SMALL_C3D, {dims_at: 250, dims_at + 1: 250})
    _one_line_error(path, "corrupted dimension|outside the parameter section|longer than its slot")


def test_corrupted_description_length_is_refused(tmp_path):
    data = real_trial_path(SMALL_C3D).read_bytes()
    record = _first_parameter_record(data, b"USED")
    body = record + 2 + 4 + 2  # type, n_dims, dims, values, desc length
    n_dims = data[body + 1]
    n_values = int(np.prod(list(data[body + 2 : body + 2 + n_dims]))) if n_dims else 1
    desc_at = body + 2 + n_dims + abs(np.int8(data[body]).item()) * n_values
    path = _mutated(tmp_path, SMALL_C3D, {desc_at: 255})
    _one_line_error(path, "not a readable C3D file")


def test_duplicate_group_number_that_crashes_ezc3d_is_refused(tmp_path):
    # found by fuzzing: group ANALOG's id -4 → -3 (POINT's) makes ezc3d 1.7.2 segfault
    path = _mutated(tmp_path, SMALL_C3D, {2908: 253})
    _one_line_error(path, "reuses group number 3")


def test_analog_count_that_crashes_ezc3d_is_refused(tmp_path):
    # found by fuzzing: ANALOG:USED 0 → 254 in a file without analog data makes ezc3d segfault
    path = _mutated(tmp_path, SMALL_C3D, {2963: 254})
    _one_line_error(path, "ANALOG:USED is 254")


@pytest.mark.parametrize("offset, value", [(9540, 119), (8371, 195)])
def test_native_crash_that_passes_validation_is_caught_in_the_child(tmp_path, offset, value):
    # found by fuzzing PlugInC3D.c3d: a parameter-name length / a record id; ezc3d segfaults
    path = _mutated(tmp_path, "PlugInC3D.c3d", {offset: value})
    c3d_guard.check_c3d_structure(path.read_bytes())  # the cheap check lets these through
    _one_line_error(path, "crashed .*SIGSEGV")
    assert os.getpid() > 0  # …and we are still here


def test_random_parameter_mutations_give_a_trial_or_a_clean_error(tmp_path):
    """A small fuzz run (the README's figures come from 3,250): always a Trial or a GaitlabError."""
    base = real_trial_path(SMALL_C3D).read_bytes()
    start = (base[0] - 1) * 512
    end = start + base[start + 2] * 512
    rng = random.Random(7)
    outcomes = {"trial": 0, "error": 0}
    for k in range(40):
        offset = rng.randrange(start + 4, end)
        path = _mutated(tmp_path, SMALL_C3D, {offset: rng.randrange(256)}, stem=f"fuzz{k}")
        try:
            assert isinstance(read_trial(path, timeout_s=5), Trial)
            outcomes["trial"] += 1
        except GaitlabError as error:
            assert "\n" not in str(error)
            outcomes["error"] += 1
    assert outcomes["trial"] > 0 and outcomes["error"] > 0


def test_raw_reader_in_child_matches_in_process():
    path = str(real_trial_path(SMALL_C3D))
    raw = run_isolated(read_c3d_raw, path, timeout_s=10, memory_bytes=2 * 1024**3)
    assert np.array_equal(raw["points"], read_c3d_raw(path)["points"], equal_nan=True)


def test_text_starting_like_a_c3d_key_is_not_taken_for_one(tmp_path):
    path = tmp_path / "apple.txt"
    path.write_text("APPLES AND PEARS\n" * 40)  # byte 2 is 'P' = 0x50
    _one_line_error(path, "neither a C3D file nor a Vicon Nexus CSV export")
