"""Safe reading of untrusted C3D files: a structural check in Python, then ezc3d in a child process.

ezc3d 1.7.2 can crash the interpreter (SIGSEGV) or spin forever on a malformed parameter section
(../shared/reference/README.md, "Known behaviour of dependencies": 77 crashes and 1 hang in 3,250
mutated files). Two layers, both always on:

1. `check_c3d_structure(data)`: walks the header and every group/parameter record of the parameter
   section (C3D User Guide ch. 3: name length, id, name, next-record offset, type, dimensions, data,
   description) and checks every length against the record and the section, and the data size the
   header announces against the file size. Cheap (~1 ms) and gives a precise message; but the
   README's fuzz figures say such checks alone miss cases, so:
2. `gaitlab.pipeline.isolation.run_isolated`: ezc3d runs in a forked child under a time limit and an
   address-space limit; the child sends back plain arrays (pickle through a pipe). A crash, a hang,
   or an out-of-memory in the child becomes a GaitlabError in the parent (`io.read`).

A fork costs a few ms (the child shares the parent's pages; ezc3d is imported before forking), far
less than a fresh interpreter (~0.3 s to import NumPy and ezc3d), so the safe read stays close to
ezc3d's raw read time.
"""

from __future__ import annotations

import struct

from gaitlab.pipeline.errors import UnsupportedFile
from gaitlab.pipeline.io.sniff import looks_like_c3d

BLOCK_BYTES = 512
PROCESSORS = {84: "<", 85: "<", 86: ">"}  # Intel, DEC (VAX floats, little-endian ints), MIPS
DATA_TYPE_BYTES = {-1: 1, 1: 1, 2: 2, 4: 4}


def check_c3d_structure(data: bytes, name: str = "the file") -> None:
    """Raise UnsupportedFile when the header or the parameter section is inconsistent (C3D spec ch. 3)."""
    if len(data) < BLOCK_BYTES:
        _bad(name, f"it has {len(data)} bytes, fewer than the 512-byte C3D header")
    if not looks_like_c3d(data):
        _bad(name, "its header lacks the C3D key byte 0x50")
    start = (data[0] - 1) * BLOCK_BYTES
    if len(data) < start + 4:
        _bad(name, f"it ends ({len(data)} bytes) before its parameter section (byte {start})")
    processor = data[start + 3]
    if processor not in PROCESSORS:
        _bad(name, f"its parameter section names processor type {processor} (expected 84, 85 or 86)")
    end = min(len(data), start + max(data[start + 2], 1) * BLOCK_BYTES)
    groups, params = _walk_parameter_records(data, start + 4, end, PROCESSORS[processor], name)
    _check_used_counts(data, PROCESSORS[processor], groups, params, name)
    _check_data_size(data, processor, name)


def _walk_parameter_records(
    data: bytes, pos: int, end: int, order: str, name: str
) -> tuple[dict[int, bytes], dict[tuple[int, bytes], int]]:
    """Check each record's lengths stay inside its own record and inside the section.

    Returns ({group id: NAME}, {(group id, NAME): byte offset of the parameter's type byte}).
    """
    groups: dict[int, bytes] = {}
    params: dict[tuple[int, bytes], int] = {}
    while pos + 4 <= end:
        name_length = abs(struct.unpack_from("b", data, pos)[0])
        record_id = struct.unpack_from("b", data, pos + 1)[0]
        if name_length == 0 or record_id == 0:
            break  # end of the parameter list
        offset_at = pos + 2 + name_length
        if offset_at + 2 > end:
            _bad(name, f"a parameter name at byte {pos} runs past the parameter section")
        next_offset = struct.unpack_from(order + "h", data, offset_at)[0]
        record_end = offset_at + next_offset if next_offset > 0 else end
        if next_offset < 0 or record_end > end:
            _bad(name, f"the parameter record at byte {pos} points outside the parameter section")
        body = offset_at + 2
        record_name = bytes(data[pos + 2 : offset_at]).upper()
        if record_id < 0:
            _check_unique_group(groups, -record_id, record_name, pos, name)
        else:
            params[(record_id, record_name)] = body
        used = (
            _parameter_body_bytes(data, body, record_end, name)
            if record_id > 0
            else _description_bytes(data, body, record_end, name)
        )
        if body + used > record_end:
            _bad(
                name,
                f"the parameter record at byte {pos} is longer than its slot "
                "(corrupted dimension or description length)",
            )
        if next_offset == 0:
            break
        pos = record_end
    return groups, params


def _check_unique_group(
    groups: dict[int, bytes], group_id: int, group_name: bytes, pos: int, name: str
) -> None:
    """Two different groups with one id crash ezc3d 1.7.2 (found by fuzzing)."""
    if groups.setdefault(group_id, group_name) != group_name:
        _bad(
            name,
            f"the group at byte {pos} reuses group number {group_id} "
            f"of group {groups[group_id].decode('latin-1')}",
        )


def _check_used_counts(
    data: bytes, order: str, groups: dict[int, bytes], params: dict[tuple[int, bytes], int], name: str
) -> None:
    """ANALOG:USED must divide the header's analog samples per frame (0 with 0): a mismatch
    crashes ezc3d 1.7.2 (found by fuzzing). A POINT:USED mismatch does not (ezc3d follows the
    header), so it is left to ezc3d."""
    n_analog = struct.unpack_from(order + "H", data, 4)[0]
    analog_used = _used_value(data, order, groups, params, b"ANALOG")
    consistent = (n_analog > 0 and n_analog % analog_used == 0) if analog_used else n_analog == 0
    if analog_used is not None and not consistent:
        _bad(name, f"ANALOG:USED is {analog_used} but the header has {n_analog} analog samples per frame")


def _used_value(
    data: bytes, order: str, groups: dict[int, bytes], params: dict[tuple[int, bytes], int], group: bytes
) -> int | None:
    group_id = next((gid for gid, gname in groups.items() if gname == group), None)
    if group_id is None:
        return None
    body = params.get((group_id, b"USED"))
    if body is None or data[body] not in (1, 2):
        return None
    n_dims = data[body + 1]
    at = body + 2 + n_dims
    if n_dims > 1 or (n_dims == 1 and data[body + 2] == 0):
        return None
    return data[at] if data[body] == 1 else struct.unpack_from(order + "H", data, at)[0]


def _parameter_body_bytes(data: bytes, body: int, record_end: int, name: str) -> int:
    """Bytes used by type, dimensions, values and description of one parameter record."""
    if body + 2 > record_end:
        _bad(name, f"the parameter record ending at byte {record_end} is truncated")
    data_type = struct.unpack_from("b", data, body)[0]
    if data_type not in DATA_TYPE_BYTES:
        _bad(name, f"a parameter at byte {body} has data type {data_type} (expected -1, 1, 2 or 4)")
    n_dims = data[body + 1]
    if n_dims > 7 or body + 2 + n_dims > record_end:
        _bad(name, f"a parameter at byte {body} declares {n_dims} dimensions")
    n_values = 1
    for dim in data[body + 2 : body + 2 + n_dims]:
        n_values *= dim
    used = 2 + n_dims + DATA_TYPE_BYTES[data_type] * n_values
    if body + used >= record_end:
        _bad(
            name,
            f"a parameter at byte {body} holds more values than its record has room for "
            "(corrupted dimension)",
        )
    return used + _description_bytes(data, body + used, record_end, name)


def _description_bytes(data: bytes, at: int, record_end: int, name: str) -> int:
    if at >= record_end:
        _bad(name, f"a description length at byte {at} lies outside its parameter record")
    return 1 + data[at]


def _check_data_size(data: bytes, processor: int, name: str) -> None:
    """The header's points × frames must fit in the file (a truncated file is refused here)."""
    order = PROCESSORS[processor]
    n_points, n_analog, first, last = struct.unpack_from(order + "HHHH", data, 2)
    sign_byte = {84: 15, 85: 13, 86: 12}[processor]  # IEEE LE, DEC (VAX), IEEE BE
    is_float = bool(data[sign_byte] & 0x80)  # header scale < 0: float data
    data_block = struct.unpack_from(order + "H", data, 16)[0]
    if data_block < 2:
        _bad(name, f"its header puts the data section at block {data_block}")
    n_frames = max(last - first + 1, 0)
    value_bytes = 4 if is_float else 2
    expected = (data_block - 1) * BLOCK_BYTES + n_frames * (4 * n_points + n_analog) * value_bytes
    if expected > len(data):
        _bad(
            name,
            f"it is truncated: its header announces {n_frames} frames "
            f"({expected} bytes) but the file has {len(data)} bytes",
        )


def _bad(name: str, reason: str) -> None:
    raise UnsupportedFile(
        f"{name} is not a readable C3D file: {reason}; re-export it from the "
        "capture software or check that the upload completed"
    )
