"""What format a trial file is, from its first bytes (never its name): the one sniffer.

    sniff(head) -> "c3d" | "vicon-csv" | None
    describe_unknown(head) -> str       why `head` is neither (for the error message)

Used by the upload check (`io.read.check_trial_file`) and by processing (`io.read.read_trial`).

    C3D                 header byte 1 = parameter-section block (≥ 2), byte 2 = key 0x50, and NUL
                        bytes in the first block (16-bit counts), which no text file has
    Vicon Nexus CSV     the first non-empty line is a section title (Devices, Trajectories, …)
                        alone in its row (any case: Nexus 1.x writes TRAJECTORIES; trailing
                        commas allowed); UTF-8 with or without BOM,
                        or Latin-1
"""

from __future__ import annotations

from typing import Literal

from gaitlab.pipeline.io.text import clean_text

TrialFormat = Literal["c3d", "vicon-csv"]
SNIFF_BYTES = 4096
C3D_BLOCK_BYTES = 512
C3D_PARAMETER_KEY = 0x50
NEXUS_SECTION_TITLES = ("Devices", "Model Outputs", "Trajectories", "Joints", "Segments", "Events")
_LOWER_TITLES = tuple(title.lower() for title in NEXUS_SECTION_TITLES)


def sniff(head: bytes) -> TrialFormat | None:
    """The format of a file starting with `head` (its first SNIFF_BYTES), or None."""
    if looks_like_c3d(head):
        return "c3d"
    if looks_like_nexus_csv(head):
        return "vicon-csv"
    return None


def looks_like_c3d(head: bytes) -> bool:
    """The C3D header's parameter-section pointer and key byte, and binary counts (NUL bytes)."""
    return (
        len(head) >= 2
        and head[1] == C3D_PARAMETER_KEY
        and head[0] >= 2
        and (len(head) < 8 or b"\x00" in head[:C3D_BLOCK_BYTES])
    )


def looks_like_nexus_csv(head: bytes) -> bool:
    """True when the first non-empty line is a Nexus section title alone in its row."""
    if b"\x00" in head:
        return False
    text = head.decode("utf-8-sig", errors="replace")
    for line in text.splitlines():
        cells = [cell.strip() for cell in line.split(",")]
        if any(cells):
            return cells[0].lower() in _LOWER_TITLES and not any(cells[1:])
    return False


def describe_unknown(head: bytes) -> str:
    """A short, safe description of what a file that is neither format starts with."""
    printable = sum(32 <= b < 127 or b in (9, 10, 13) for b in head) / max(len(head), 1)
    if printable < 0.9:
        return f"it starts with binary bytes {head[:4].hex(' ')} and has no C3D header key (0x50)"
    first = next((line for line in head.decode("latin-1").splitlines() if line.strip()), "")
    return (
        f"its first line is '{clean_text(first[:60])}', not a Nexus section title (Devices, Trajectories, …)"
    )
