"""Text from files is decoded once, at the io boundary: no lone surrogate, control or bidi
character ever leaves pipeline.io (labels, descriptions, event names), on a real C3D whose label
bytes are mutated, and on Nexus CSV cells."""

from __future__ import annotations

import json
import unicodedata

import pytest

from gaitlab.pipeline.errors import GaitlabError, escape_controls
from gaitlab.pipeline.io.read import read_trial
from gaitlab.pipeline.io.text import clean_text

from data_paths import real_trial_path

SMALL_C3D = "PiG_Calibration3_FF.c3d"
MUTATIONS = {  # label (4 bytes in POINT:LABELS) → hostile bytes
    b"LASI": b"L\xc9SI",  # a Latin-1 byte, invalid alone in UTF-8
    b"RASI": b"\xff\x80\xffI",  # bytes that are never UTF-8
    b"LPSI": b"\x1b[2J",  # a terminal escape sequence
    b"RPSI": b"\xe2\x80\xaeX",  # U+202E RIGHT-TO-LEFT OVERRIDE, then X
}


def _safe(text: str) -> bool:
    return not any(unicodedata.category(ch) in ("Cs", "Cc", "Cf") for ch in text)


@pytest.fixture(scope="module")
def mutated(tmp_path_factory):
    data = bytearray(real_trial_path(SMALL_C3D).read_bytes())
    start = (data[0] - 1) * 512
    section = bytes(data[start : start + data[start + 2] * 512])
    for label, hostile in MUTATIONS.items():  # first occurrence: POINT:LABELS
        at = section.index(label)
        data[start + at : start + at + 4] = hostile
    path = tmp_path_factory.mktemp("hostile") / "hostile.c3d"
    path.write_bytes(bytes(data))
    return path


def test_mutated_label_bytes_come_out_clean(mutated):
    trial = read_trial(mutated)
    texts = list(trial.marker_labels) + list(trial.marker_descriptions) + list(trial.warnings)
    assert all(_safe(text) for text in texts)
    json.dumps(texts, ensure_ascii=False).encode("utf-8")  # strict: no surrogates
    labels = set(trial.marker_labels)
    assert {"L\ufffdSI", "\ufffd\ufffd\ufffdI", "[2J", "X"} <= labels
    assert "LASI" not in labels and "LKNE" in labels  # the rest is untouched


def test_processing_the_mutated_file_gives_a_safe_one_line_error(mutated):
    from gaitlab.pipeline.process import process_trial

    with pytest.raises(GaitlabError, match="required marker") as info:
        process_trial(mutated)
    message = str(info.value)
    assert message.isprintable() and _safe(message)
    message.encode("utf-8")


@pytest.mark.parametrize(
    "raw, expected",
    [
        (b"L\xc9ASI".decode("utf-8", "surrogateescape"), "L\ufffdASI"),
        (b"\xff\x80\xff".decode("utf-8", "surrogateescape"), "\ufffd\ufffd\ufffd"),
        ("\ud800X", "\ufffdX"),
        ("A\u202eB\x1b[2J\tC\u200f", "AB[2J C"),
        ("R\u00e9f\u00e9rence", "R\u00e9f\u00e9rence"),
    ],
)
def test_clean_text(raw, expected):
    assert clean_text(raw) == expected


def test_escape_controls_is_idempotent_and_keeps_ordinary_text():
    text = "bad \x1b[2J cell \u202e é ü"
    once = escape_controls(text)
    assert once == "bad \\x1b[2J cell \\u202e é ü" and escape_controls(once) == once
