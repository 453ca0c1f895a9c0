"""Read any supported trial file into a `Trial`, detecting the format from the content (not the name).

    C3D                 header byte 1 = parameter-section block (≥ 2), byte 2 = key 0x50;
                        read safely: structural check, then ezc3d in a child with a time limit
    Vicon Nexus CSV     first non-empty line is a section title (Devices, Trajectories, …)
"""
from __future__ import annotations

import os
from pathlib import Path

from gaitlab.pipeline.io import c3d_guard
from gaitlab.pipeline.io.c3d_reader import read_c3d_raw, trial_from_raw
from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.io.nexus_csv import looks_like_nexus_csv, read_nexus_csv
from gaitlab.pipeline.io.trial import Trial

SNIFF_BYTES = 4096


def read_trial(path: str | os.PathLike, *, timeout_s: float = 60.0) -> Trial:
    """Read a C3D or Vicon Nexus CSV trial; any problem with the file is a one-line GaitlabError."""
    file = Path(path)
    head = _head(file)
    if not head.strip():
        raise GaitlabError(f"{file} is empty; upload or export the trial again")
    if c3d_guard.looks_like_c3d(head):
        return read_c3d_safely(file, timeout_s=timeout_s)
    if looks_like_nexus_csv(head):
        return read_nexus_csv(file)
    raise GaitlabError(f"{file} is neither a C3D file nor a Vicon Nexus CSV export: "
                       f"{_describe(head)}; give a .c3d file or a CSV exported from Nexus")


def read_c3d_safely(path: str | os.PathLike, *, timeout_s: float = 60.0) -> Trial:
    """Untrusted C3D → Trial: structure check, then ezc3d in a forked child (`c3d_guard`)."""
    file = Path(path)
    try:
        data = file.read_bytes()
    except OSError as error:
        raise GaitlabError(f"cannot read {file}: {error.strerror}") from error
    c3d_guard.check_c3d_structure(data, str(file))
    import ezc3d  # noqa: F401 — imported before the fork so the child need not import it

    memory_bytes = c3d_guard.CHILD_MEMORY_BYTES + c3d_guard.MEMORY_PER_FILE_BYTE * len(data)
    raw = c3d_guard.run_isolated(read_c3d_raw, str(file), timeout_s=timeout_s, what=str(file),
                                 memory_bytes=memory_bytes)
    return trial_from_raw(raw)


def _head(file: Path) -> bytes:
    try:
        with file.open("rb") as stream:
            return stream.read(SNIFF_BYTES)
    except FileNotFoundError:
        raise GaitlabError(f"{file} does not exist; check the path") from None
    except IsADirectoryError:
        raise GaitlabError(f"{file} is a directory, not a trial file; give a .c3d or .csv file") \
            from None
    except OSError as error:
        raise GaitlabError(f"cannot read {file}: {error.strerror}") from error


def _describe(head: bytes) -> str:
    """A short, safe description of what the file starts with."""
    printable = sum(32 <= b < 127 or b in (9, 10, 13) for b in head) / max(len(head), 1)
    if printable < 0.9:
        return f"it starts with binary bytes {head[:4].hex(' ')} and has no C3D header key (0x50)"
    first = next((line for line in head.decode("latin-1").splitlines() if line.strip()), "")
    return f"its first line is '{first[:60]}', not a Nexus section title (Devices, Trajectories, …)"
