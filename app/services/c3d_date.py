"""The recording date a C3D file's parameters give, read in the API process by a small, bounded,
pure-Python walk of the file's parameter section (C3D User Guide ch. 3), no ezc3d:

    c3d_date(path) -> date | None            the date, or None (no date, or not a readable C3D)
    read_parameters(head, wanted) -> {(GROUP, NAME): value}   those parameters, from the first bytes
    parse_date_value(value) -> date | None   a date from such a value (numbers or text)

`gaitlab.app.services.visits.file_date` calls it at upload. Why it is safe on a hostile file in
the API process (ezc3d is not: it can crash or hang on a malformed parameter section, so the
processing reads files in an isolated child, `pipeline.isolation`): it reads at most `HEAD_BYTES`
(the 512-byte header and a parameter section of at most 255 blocks, wherever byte 0 puts it), it
is plain `struct` over those bytes (no native code), every record's lengths are checked against
the section before use, each record moves the walk forward (a loop ends within the section's
bytes), and it only decodes the few date parameters (their size is bounded by their record). Any
inconsistency gives None: the processing reads the file properly later and says what is wrong.
The date used to be read by ezc3d in a fresh interpreter (~0.5 s+ per upload); see docs/web.md.
"""

from __future__ import annotations

import math
import re
import struct
from collections.abc import Sequence
from datetime import UTC, date, datetime
from pathlib import Path

# Where C3D writers keep the recording date (group, parameter); the first readable one wins.
DATE_PARAMETERS = (
    ("TRIAL", "DATE"),
    ("SUBJECTS", "DATE"),
    ("PROCESSING", "DATE"),
    ("MANUFACTURER", "DATE"),
    ("EVENT_CONTEXT", "DATE"),
)
_DATE_TEXT = (
    re.compile(r"(?P<y>\d{4})[-/.,\s]+(?P<m>\d{1,2})[-/.,\s]+(?P<d>\d{1,2})"),
    re.compile(r"(?P<d>\d{1,2})[-/.](?P<m>\d{1,2})[-/.](?P<y>\d{4})"),
)
BLOCK_BYTES = 512
MAX_SECTION_BLOCKS = 255  # the parameter section's block count is one byte
HEAD_BYTES = 2 * MAX_SECTION_BLOCKS * BLOCK_BYTES + BLOCK_BYTES  # header + furthest section start + section
_BYTE_ORDER = {84: "<", 85: "<", 86: ">"}  # Intel, DEC (VAX floats, little-endian ints), MIPS
_TYPE_BYTES = {-1: 1, 1: 1, 2: 2, 4: 4}  # char, byte, int16, float32

ParameterValue = list[str] | list[float]


def c3d_date(path: str | Path) -> date | None:
    """The recording date a C3D file's parameters give (`DATE_PARAMETERS`, in that order), else None.
    Reads at most `HEAD_BYTES` of the file."""
    with open(path, "rb") as file:
        head = file.read(HEAD_BYTES)
    found = read_parameters(head, DATE_PARAMETERS)
    for key in DATE_PARAMETERS:
        if key in found:
            day = parse_date_value(found[key])
            if day is not None:
                return day
    return None


def read_parameters(head: bytes, wanted: Sequence[tuple[str, str]]) -> dict[tuple[str, str], ParameterValue]:
    """The `wanted` (GROUP, NAME) parameters present in a C3D file's first bytes, decoded: text as
    strings, numbers as floats, flattened in the file's order ({} when the header or the parameter
    section is not consistent; a parameter whose data does not fit its record is left out)."""
    if len(head) < BLOCK_BYTES or head[1] != 0x50 or head[0] < 2:
        return {}
    start = (head[0] - 1) * BLOCK_BYTES
    if len(head) < start + 4 or head[start + 3] not in _BYTE_ORDER:
        return {}
    processor = head[start + 3]
    end = min(len(head), start + max(head[start + 2], 1) * BLOCK_BYTES)
    keys = {(group.upper().encode("latin-1"), name.upper().encode("latin-1")) for group, name in wanted}
    return _walk(head, start + 4, end, processor, keys)


def _walk(
    data: bytes, pos: int, end: int, processor: int, keys: set[tuple[bytes, bytes]]
) -> dict[tuple[str, str], ParameterValue]:
    order = _BYTE_ORDER[processor]
    groups: dict[int, bytes] = {}
    wanted: list[tuple[int, bytes, int, int]] = []  # (group id, name, body start, record end)
    while pos + 4 <= end:
        signed_length, record_id = struct.unpack_from("bb", data, pos)
        name_length = abs(signed_length)  # negative: a locked record
        if name_length == 0 or record_id == 0:
            break  # the end of the parameter list
        offset_at = pos + 2 + name_length
        if offset_at + 2 > end:
            return {}
        next_offset = struct.unpack_from(order + "h", data, offset_at)[0]
        if next_offset < 0:
            return {}
        record_end = min(offset_at + next_offset, end) if next_offset > 0 else end
        name = data[pos + 2 : offset_at].upper()
        if record_id < 0:
            groups.setdefault(-record_id, name)
        else:
            wanted.append((record_id, name, offset_at + 2, record_end))
        if next_offset == 0:
            break
        pos = record_end  # > pos: the walk always moves on, and never past `end`
    found: dict[tuple[str, str], ParameterValue] = {}
    for group_id, name, body, record_end in wanted:
        group = groups.get(group_id, b"")
        if (group, name) in keys:
            value = _value(data, body, record_end, order, processor)
            if value is not None:
                found[(group.decode("latin-1"), name.decode("latin-1"))] = value
    return found


def _value(data: bytes, body: int, record_end: int, order: str, processor: int) -> ParameterValue | None:
    """A parameter's data (strings for char, numbers else), or None when it does not fit its record."""
    if body + 2 > record_end:
        return None
    kind, n_dims = struct.unpack_from("bB", data, body)
    if kind not in _TYPE_BYTES or body + 2 + n_dims > record_end:
        return None
    dims = list(data[body + 2 : body + 2 + n_dims])
    start = body + 2 + n_dims
    count = 1
    for d in dims:
        count *= d
        if count * _TYPE_BYTES[kind] > record_end - start:
            return None
    raw = data[start : start + count * _TYPE_BYTES[kind]]
    if kind == -1:
        width = dims[0] if dims else 1
        text = raw.decode("latin-1")
        return [text[i : i + width].strip() for i in range(0, len(text), width)] if width else []
    if kind == 1:
        return [float(b) for b in raw]
    if kind == 2:
        return [float(v) for v in struct.unpack(f"{order}{count}h", raw)]
    if processor == 85:  # DEC: VAX F-floats: swap the 16-bit words, then IEEE / 4
        swapped = b"".join(raw[i + 2 : i + 4] + raw[i : i + 2] for i in range(0, len(raw), 4))
        return [v / 4 for v in struct.unpack(f"<{count}f", swapped)]
    return [float(v) for v in struct.unpack(f"{order}{count}f", raw)]


def parse_date_value(value: Sequence[object] | str | None) -> date | None:
    """A date from a C3D parameter value: numbers (year, month, day) or text such as
    "2026-03-02", "2026,3,2" or "02/03/2026" (day first, as European labs write it)."""
    if isinstance(value, (list, tuple)) and value and all(isinstance(v, (int, float)) for v in value):
        numbers = [
            int(v) for v in value[:3] if isinstance(v, (int, float)) and math.isfinite(v) and abs(v) < 1e5
        ]
        return _date_or_none(*numbers) if len(numbers) == 3 else None
    text = " ".join(str(v) for v in value) if isinstance(value, (list, tuple)) else str(value or "")
    for pattern in _DATE_TEXT:
        match = pattern.search(text)
        if match:
            return _date_or_none(int(match["y"]), int(match["m"]), int(match["d"]))
    return None


def _date_or_none(year: int, month: int, day: int) -> date | None:
    try:
        found = date(year, month, day)
    except ValueError:
        return None
    return found if date(1980, 1, 1) <= found <= datetime.now(UTC).date() else None
