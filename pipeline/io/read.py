"""Read any supported trial file into a `Trial`, the format told by `io.sniff` (content, not name).

read_trial(path) -> Trial               C3D (structural check, then ezc3d in an isolated child)
                                        or Vicon Nexus CSV
check_trial_file(path) -> format        the upload check: format and, for C3D, the structural
                                        check (for CSV the line limits), without parsing the
                                        trial (UnsupportedFile)
"""

from __future__ import annotations

import os
from pathlib import Path

from gaitlab.pipeline.errors import GaitlabError, UnsupportedFile
from gaitlab.pipeline.io import c3d_guard
from gaitlab.pipeline.io.c3d_reader import read_c3d_raw, trial_from_raw
from gaitlab.pipeline.io.nexus_csv import read_nexus_csv
from gaitlab.pipeline.io.nexus_sections import check_file_limits
from gaitlab.pipeline.io.sniff import SNIFF_BYTES, TrialFormat, describe_unknown, sniff
from gaitlab.pipeline.io.trial import Trial
from gaitlab.pipeline.isolation import IsolatedFailure, run_isolated

CHILD_MEMORY_BYTES = 2 * 1024**3  # address space the reading child may add to the parent's
MEMORY_PER_FILE_BYTE = 16  # ezc3d needs ~9× the file size (walk.c3d: 41 MB)


def read_trial(path: str | os.PathLike[str], *, timeout_s: float = 60.0) -> Trial:
    """Read a C3D or Vicon Nexus CSV trial; any problem with the file is a one-line GaitlabError."""
    file = Path(path)
    fmt = trial_format(file)
    if fmt == "c3d":
        return read_c3d_safely(file, timeout_s=timeout_s)
    return read_nexus_csv(file)


def trial_format(file: Path, name: str | None = None) -> TrialFormat:
    """The file's format from its content; UnsupportedFile (naming `name`, else the path) when it
    is empty or neither format."""
    name = name or str(file)
    head = _head(file)
    if not head.strip():
        raise UnsupportedFile(f"{name} is empty; export or upload the trial again")
    fmt = sniff(head)
    if fmt is None:
        raise UnsupportedFile(
            f"{name} is neither a C3D file nor a Vicon Nexus CSV export: "
            f"{describe_unknown(head)}; give a .c3d file or a CSV exported from Nexus"
        )
    return fmt


def check_trial_file(path: str | os.PathLike[str], name: str = "the file") -> TrialFormat:
    """The upload check: format from the content, and for a C3D the structural check
    (`c3d_guard.check_c3d_structure`: truncated or inconsistent files), for a CSV the line limits
    (`nexus_sections.check_file_limits`). Messages name `name`."""
    file = Path(path)
    fmt = trial_format(file, name)
    if fmt == "c3d":
        c3d_guard.check_c3d_structure(file.read_bytes(), name)
    else:
        check_file_limits(file, name)
    return fmt


def read_c3d_safely(path: str | os.PathLike[str], *, timeout_s: float = 60.0) -> Trial:
    """Untrusted C3D → Trial: structure check, then ezc3d in an isolated child."""
    file = Path(path)
    try:
        data = file.read_bytes()
    except OSError as error:
        raise GaitlabError(f"cannot read {file}: {error.strerror}") from error
    c3d_guard.check_c3d_structure(data, str(file))
    memory_bytes = CHILD_MEMORY_BYTES + MEMORY_PER_FILE_BYTE * len(data)
    try:
        raw = run_isolated(read_c3d_raw, str(file), timeout_s=timeout_s, memory_bytes=memory_bytes)
    except IsolatedFailure as failure:
        if failure.kind == "exception":  # read_c3d_raw turns ezc3d's errors into GaitlabErrors
            raise RuntimeError(f"reading {file} failed: {failure}\n{failure.traceback}") from None
        raise _c3d_failure(failure, str(file), timeout_s) from None
    return trial_from_raw(raw)


def _c3d_failure(failure: IsolatedFailure, what: str, timeout_s: float) -> UnsupportedFile:
    """The C3D reader's child gave no result (a time-out, out of memory, a native crash): the
    file is the cause; say so for the user."""
    if failure.kind == "timeout":
        return UnsupportedFile(
            f"reading {what} took longer than {timeout_s:g} s (the C3D reader "
            "hangs on this file: its parameter section is probably corrupted); "
            "re-export it from the capture software"
        )
    if failure.kind == "memory":
        return UnsupportedFile(
            f"{what} could not be read as a C3D file (it needs more memory than "
            "any gait trial would: corrupted sizes); re-export it from the "
            "capture software"
        )
    return UnsupportedFile(
        f"the C3D reader crashed on {what} ({failure}): the file is "
        "malformed; re-export it from the capture software"
    )


def _head(file: Path) -> bytes:
    try:
        with file.open("rb") as stream:
            return stream.read(SNIFF_BYTES)
    except FileNotFoundError:
        raise GaitlabError(f"{file} does not exist; check the path") from None
    except IsADirectoryError:
        raise GaitlabError(f"{file} is a directory, not a trial file; give a .c3d or .csv file") from None
    except OSError as error:
        raise GaitlabError(f"cannot read {file}: {error.strerror}") from error
