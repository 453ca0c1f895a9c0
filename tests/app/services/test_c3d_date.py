"""The upload's date reader (`c3d_date`): a bounded pure-Python walk of a C3D's parameter section,
run in the API process. It must read what ezc3d reads (every parameter of the real files in
tests/data, Intel and DEC processors), find the dates C3D writers store, and stay harmless on
hostile files: mutated and truncated real files and crafted headers give a date or None, never an
exception, within a bounded time and a bounded read."""

from __future__ import annotations

import random
import struct
import time
from datetime import date
from pathlib import Path

import ezc3d
import numpy as np
import pytest

from gaitlab.app.services import c3d_date as c3d_date_module
from gaitlab.app.services.c3d_date import HEAD_BYTES, c3d_date, parse_date_value, read_parameters
from tests.conftest import real_trial_path

FILES = ("walk.c3d", "PiG_Motion3_FF.c3d", "PiG_Calibration3_FF.c3d", "PlugInC3D.c3d")  # the last: DEC


def _same_text(ezc3d_text: str, ours: str) -> bool:
    # ezc3d keeps a byte that is not UTF-8 as a surrogate escape; ours decodes Latin-1
    return ezc3d_text.strip().encode("utf-8", "surrogateescape") == ours.encode("latin-1")


@pytest.mark.parametrize("name", FILES)
def test_the_walk_reads_every_parameter_as_ezc3d_does(name):
    path = real_trial_path(name)
    parameters = ezc3d.c3d(str(path))["parameters"]
    keys = [
        (group, key)
        for group, body in parameters.items()
        if isinstance(body, dict)
        for key, value in body.items()
        if isinstance(value, dict) and "value" in value
    ]
    ours = read_parameters(path.read_bytes(), keys)
    compared = 0
    for group, key in keys:
        theirs = parameters[group][key]["value"]
        mine = ours.get((group.upper(), key.upper()))
        if mine is None:  # ezc3d adds some empty defaults (ANALOG:FORMAT, ...) not in the file
            assert len(theirs) == 0 or np.size(theirs) == 0, (group, key)
            continue
        if isinstance(theirs, list):
            assert len(theirs) == len(mine) and all(map(_same_text, theirs, mine)), (group, key)
        else:
            assert np.allclose(np.asarray(theirs, float).ravel(order="F"), mine, equal_nan=True), (group, key)
        compared += 1
    assert compared > 40


def _dated(tmp_path: Path, name: str, group: str, value) -> Path:
    c3d = ezc3d.c3d(str(real_trial_path(name)))
    c3d.add_parameter(group, "DATE", value)
    out = tmp_path / f"{group}-{name}"
    c3d.write(str(out))
    return out


def test_dates_as_c3d_writers_store_them(tmp_path):
    assert c3d_date(_dated(tmp_path, "PiG_Calibration3_FF.c3d", "TRIAL", [2026, 3, 2])) == date(2026, 3, 2)
    assert c3d_date(_dated(tmp_path, "PiG_Motion3_FF.c3d", "TRIAL", [2025.0, 11.0, 20.0])) == date(
        2025, 11, 20
    )
    assert c3d_date(_dated(tmp_path, "PlugInC3D.c3d", "PROCESSING", "20/11/2025")) == date(2025, 11, 20)
    assert c3d_date(_dated(tmp_path, "PiG_Motion3_FF.c3d", "SUBJECTS", ["2024-02-29"])) == date(2024, 2, 29)
    for name in FILES:
        assert c3d_date(real_trial_path(name)) is None  # none of them carries a date
    assert parse_date_value([float("nan"), 1.0, 1.0]) is None and parse_date_value([1e300, 1, 1]) is None
    assert parse_date_value([float("inf"), 1, 1]) is None


def _mutants(data: bytes, count: int, seed: int) -> list[bytes]:
    """Byte flips inside the parameter section, truncations, and the section's own header changed."""
    rng = random.Random(seed)
    start = (data[0] - 1) * 512
    end = start + data[start + 2] * 512
    out = []
    for _ in range(count):
        buf = bytearray(data[:HEAD_BYTES])
        for _ in range(rng.randint(1, 12)):
            buf[rng.randrange(start, end)] = rng.randrange(256)
        out.append(bytes(buf))
    out += [data[: rng.randrange(0, end + 1)] for _ in range(count // 4)]
    for first, blocks, processor in ((255, 1, 84), (2, 255, 84), (data[0], 255, 85), (data[0], 0, 86)):
        buf = bytearray(data[:HEAD_BYTES])
        buf[0], buf[start + 2], buf[start + 3] = first, blocks, processor
        out.append(bytes(buf))
    return out


def _crafted(data: bytes) -> list[bytes]:
    """Records pointing at themselves or far away, a parameter with dimensions 255^7."""
    start = (data[0] - 1) * 512
    head = bytes(data[: start + 4])
    group = struct.pack("<bb", 5, -1) + b"TRIAL" + struct.pack("<h", 3) + b"\x00"
    looped = (
        struct.pack("<bb", 4, 1)
        + b"DATE"
        + struct.pack("<h", 0x7FFF)
        + struct.pack("<bB", 4, 7)
        + b"\xff" * 7
    )
    self_pointing = struct.pack("<bb", 4, -2) + b"SELF" + struct.pack("<h", -6)
    return [head + group + looped + b"\0" * 1024, head + self_pointing + group + b"\0" * 600]


def test_hostile_files_give_a_date_or_none_quickly(tmp_path):
    base = _dated(tmp_path, "PiG_Calibration3_FF.c3d", "TRIAL", [2026, 3, 2]).read_bytes()
    cases = _mutants(base, 600, seed=14) + _crafted(base)
    started = time.perf_counter()
    found = [read_parameters(case, [("TRIAL", "DATE")]).get(("TRIAL", "DATE")) for case in cases]
    elapsed = time.perf_counter() - started
    days = [parse_date_value(value) for value in found if value is not None]
    assert all(d is None or isinstance(d, date) for d in days)
    assert date(2026, 3, 2) in days  # most mutants miss the date record: it survives them
    assert elapsed < 10.0, elapsed  # ~0.1 ms a file; a loop that did not move on would never end
    path = tmp_path / "m.c3d"
    for case in cases[:50]:
        path.write_bytes(case)
        assert c3d_date(path) in (None, date(2026, 3, 2))


class _CountingFile:
    def __init__(self, path, mode, reads: list[int]):
        self.file, self.reads = open(path, mode), reads  # noqa: SIM115 — closed in __exit__

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.file.close()

    def read(self, size=-1):
        self.reads.append(size)
        return self.file.read(size)


def test_the_read_is_bounded(tmp_path, monkeypatch):
    """Only the first HEAD_BYTES of a file are read, however large it is."""
    base = _dated(tmp_path, "PiG_Motion3_FF.c3d", "TRIAL", [2026, 3, 2])
    reads: list[int] = []
    monkeypatch.setattr(
        c3d_date_module, "open", lambda path, mode: _CountingFile(path, mode, reads), raising=False
    )
    assert c3d_date(base) == date(2026, 3, 2)
    assert reads == [HEAD_BYTES] and HEAD_BYTES < 300_000 < base.stat().st_size
