"""The recording date a C3D file's parameters give, read with ezc3d in a child process of its own:

    python -m gaitlab.app.services.c3d_date PATH     prints YYYY-MM-DD, or nothing

`gaitlab.app.services.visits.file_date` runs it at upload (this module imports only ezc3d and
numpy, so the child starts in about half a second); its memory is limited by the child itself.
"""

from __future__ import annotations

import re
import resource
import sys
from datetime import UTC, date, datetime
from typing import Any

import ezc3d
import numpy as np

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
DATE_READ_MEMORY_BYTES = 2 << 30  # the child's address space: interpreter + ezc3d + the whole file


def c3d_date(path: str) -> date | None:
    """The recording date a C3D file's parameters give (`DATE_PARAMETERS`), else None.
    Runs ezc3d on an uploaded file: the service calls it through `file_date` (a child process)."""
    parameters = ezc3d.c3d(path)["parameters"]
    for group, name in DATE_PARAMETERS:
        value = (parameters.get(group) or {}).get(name)
        if isinstance(value, dict):
            day = parse_date_value(value.get("value"))
            if day is not None:
                return day
    return None


def parse_date_value(value: Any) -> date | None:
    """A date from a C3D parameter value: numbers (year, month, day) or text such as
    "2026-03-02", "2026,3,2" or "02/03/2026" (day first, as European labs write it)."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(value, list) and value and all(isinstance(v, (int, float)) for v in value):
        numbers = [int(v) for v in value[:3]]
        return _date_or_none(*numbers) if len(numbers) == 3 else None
    text = " ".join(str(v) for v in value) if isinstance(value, list) else str(value or "")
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


def _print_c3d_date(path: str) -> None:
    """The child's side of `file_date`: limit memory, read, print the date (or nothing)."""
    resource.setrlimit(resource.RLIMIT_AS, (DATE_READ_MEMORY_BYTES, DATE_READ_MEMORY_BYTES))
    day = c3d_date(path)
    print(day.isoformat() if day else "")


if __name__ == "__main__":
    _print_c3d_date(sys.argv[1])
