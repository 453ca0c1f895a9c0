"""Checks an upload must pass before it is stored: what format it is (from the content, never the
name) and, for C3D, that the file is as long as its own header says.

This does not parse trials (that is `pipeline`'s job, done in a worker's child process because
ezc3d can crash or hang on hostile files); it rejects at once what is plainly not a trial: empty,
random or truncated files.

C3D header (c3d.org, "The C3D file format", ch. 2; 16-bit words): byte 1 = first parameter
block, byte 2 = 0x50; word 2 = points, 3 = analog samples per frame (all channels), 4/5 = first/last
frame, 7–8 = scale factor (negative: float data), 9 = first data block. The parameter section's
byte 4 names the processor (84 Intel, 85 DEC, 86 MIPS: big-endian). Data bytes per frame =
(4·points + analog) · (4 if float else 2).
"""
from __future__ import annotations

import struct
from pathlib import Path

from gaitlab.pipeline.errors import GaitlabError

BLOCK = 512
VICON_SECTIONS = ("Devices", "Trajectories", "Model Outputs", "Joints", "Segments")


class UnsupportedFile(GaitlabError):
    """The upload is not a C3D or Vicon Nexus CSV file, or is damaged (HTTP 422)."""


def detect_format(path: Path, size_bytes: int) -> str:
    """"c3d" or "vicon-csv", or raise UnsupportedFile saying what is wrong."""
    if size_bytes == 0:
        raise UnsupportedFile("the file is empty; upload a C3D or Vicon Nexus CSV trial")
    with open(path, "rb") as f:
        head = f.read(BLOCK * 4)
    if len(head) >= 2 and head[1] == 0x50:
        check_c3d(path, size_bytes)
        return "c3d"
    if _looks_like_vicon_csv(head):
        return "vicon-csv"
    raise UnsupportedFile("the file is neither a C3D file nor a Vicon Nexus CSV export "
                          "(checked from its content)")


def _looks_like_vicon_csv(head: bytes) -> bool:
    if b"\x00" in head:
        return False
    try:
        text = head.decode("utf-8-sig")
    except UnicodeDecodeError:
        text = head.decode("latin-1")
    lines = [line.strip() for line in text.splitlines() if line.strip()]
    return bool(lines) and lines[0].split(",")[0].strip() in VICON_SECTIONS


def check_c3d(path: Path, size_bytes: int) -> None:
    """Raise UnsupportedFile when the C3D header and parameter section contradict the file size."""
    if size_bytes < 2 * BLOCK:
        raise UnsupportedFile(f"the C3D file is truncated: {size_bytes} bytes, shorter than its "
                              "header and parameter section")
    with open(path, "rb") as f:
        header = f.read(BLOCK)
        first_param_block = header[0]
        if first_param_block < 2:
            raise UnsupportedFile("the C3D header points to no parameter section; the file is damaged")
        f.seek((first_param_block - 1) * BLOCK)
        param_head = f.read(4)
    if len(param_head) < 4:
        raise UnsupportedFile("the C3D file is truncated before its parameter section")
    n_param_blocks, processor = param_head[2], param_head[3]
    if processor not in (84, 85, 86):
        raise UnsupportedFile(f"the C3D parameter section names an unknown processor type "
                              f"({processor}); the file is damaged")
    if (first_param_block - 1 + n_param_blocks) * BLOCK > size_bytes:
        raise UnsupportedFile("the C3D file is truncated inside its parameter section")
    expected = _expected_c3d_bytes(header, processor)
    if expected is not None and size_bytes < expected:
        raise UnsupportedFile(f"the C3D file is truncated: its header describes {expected} bytes "
                              f"but the file has {size_bytes}; upload the complete file")


def _expected_c3d_bytes(header: bytes, processor: int) -> int | None:
    order = ">" if processor == 86 else "<"
    points, analog, first, last = struct.unpack(order + "4H", header[2:10])
    data_start_block = struct.unpack(order + "H", header[16:18])[0]
    if last < first or data_start_block < 2:
        return None                          # frame count kept elsewhere (> 65535 frames)
    sign_byte = {84: header[15], 85: header[13], 86: header[12]}[processor]
    word_bytes = 4 if sign_byte & 0x80 else 2
    frames = last - first + 1
    return (data_start_block - 1) * BLOCK + frames * (4 * points + analog) * word_bytes
