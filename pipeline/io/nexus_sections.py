"""Vicon Nexus CSV text → sections and column groups (grammar: ../shared/reference/formulas.md §5).

    split_sections(text, file) -> (sections by title, Events rows)

A file is a series of sections separated by a blank line (a line whose fields are all empty, e.g.
the `,,,,` padding Nexus writes to the widest section's width). Each section but Events is

    title                      alone in the first field (Nexus 1.x may write it in capitals)
    rate in Hz                 Devices: the analog rate; the others: the marker rate
    names                      each group's name in the first column of the group
    components                 lead columns `Frame` [`Sub Frame`] (Nexus 2) or `Frame`/`Field #`
                               alone (Nexus 1.x), then e.g. X Y Z | Fx Fy Fz | RX RY RZ TX TY TZ |
                               Magnitude( X ) | …
    units (optional)           `mm`, `N`, `N.mm`, `deg`, …; Nexus 1.x may leave it out
    data rows                  lead columns, then values; an empty field is a gap (NaN)

A group spans from its named column to the next named column (or the last column with a
component). Limits, checked before any field is split so that a hostile line is refused at once:
MAX_LINE_CHARS per line, MAX_COLUMNS per line, MAX_SECTION_CELLS values per section.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gaitlab.pipeline.errors import GaitlabError, UnsupportedFile
from gaitlab.pipeline.io.sniff import NEXUS_SECTION_TITLES
from gaitlab.pipeline.io.text import clean_text

MAX_LINE_CHARS = 400_000  # a 300-marker Trajectories row at 20 characters a field is 18 000
MAX_COLUMNS = 20_000  # a full-body Nexus export has a few hundred columns
MAX_SECTION_CELLS = 60_000_000  # e.g. 10 min of 2 kHz analog × 50 channels (480 MB as floats)
LEAD_COMPONENTS = ("frame", "sub frame", "field #", "field", "subframe")
TITLES = {title.lower(): title for title in NEXUS_SECTION_TITLES}


@dataclass(frozen=True)
class Group:
    """One named block of columns: `Subject:LASI` X Y Z, `Force Plate #1 - Force` Fx Fy Fz, …"""

    name: str
    start: int  # first value column in `Section.values`
    components: tuple[str, ...]
    units: tuple[str, ...]


@dataclass(frozen=True)
class Section:
    """One section: its rate, its named column groups and its values (n_rows, n_value_columns)."""

    title: str
    line: int  # 1-based line number of the title
    rate_hz: float
    groups: tuple[Group, ...]
    lead: tuple[float, ...]  # the first row's lead values (Frame [, Sub Frame])
    values: np.ndarray  # (n_rows, n_value_columns) float, NaN for empty fields

    def block(self, group: Group, width: int = 3) -> np.ndarray:
        return self.values[:, group.start : group.start + width]


def split_sections(text: str, file: Path) -> tuple[dict[str, Section], list[list[str]]]:
    """Sections by (canonical) title and the Events section's rows (without its header)."""
    lines = text.splitlines()
    _check_line_limits(lines, file)
    sections: dict[str, Section] = {}
    events: list[list[str]] = []
    i = 0
    while i < len(lines):
        if _blank(lines[i]):
            i += 1
            continue
        end = next((j for j in range(i + 1, len(lines)) if _blank(lines[j])), len(lines))
        title = _title(lines[i], i + 1, file)
        if title == "Events":
            events = [_fields(line) for line in lines[i + 2 : end]]
        elif title not in sections:  # a repeated section: the first one counts
            sections[title] = _section(title, lines[i:end], i + 1, file)
        i = end
    return sections, events


def check_file_limits(file: Path, name: str) -> None:
    """The line limits on a file on disk, streamed (the upload check: refused before it is stored)."""
    with file.open("rb") as stream:
        for number, line in enumerate(stream, start=1):
            _check_line(len(line.rstrip(b"\r\n")), line.count(b","), number, name)


def _check_line_limits(lines: list[str], file: Path) -> None:
    for number, line in enumerate(lines, start=1):
        _check_line(len(line), line.count(","), number, str(file))


def _check_line(n_chars: int, n_commas: int, number: int, file: str) -> None:
    if n_chars > MAX_LINE_CHARS:
        raise UnsupportedFile(
            f"{file} line {number} has {n_chars} characters, more than the "
            f"{MAX_LINE_CHARS} any Nexus export has; the file is damaged or "
            "not a Nexus CSV"
        )
    if n_commas >= MAX_COLUMNS:
        raise UnsupportedFile(
            f"{file} line {number} has {n_commas + 1} columns, more than the "
            f"{MAX_COLUMNS} any Nexus export has; the file is damaged or not a "
            "Nexus CSV"
        )


def _blank(line: str) -> bool:
    return not line.replace(",", "").strip()


def _fields(line: str) -> list[str]:
    """One line's fields, stripped; csv quoting only where a quote appears (Events descriptions)."""
    cells = next(csv.reader([line])) if '"' in line else line.split(",")
    return [cell.strip() for cell in cells]


def _title(line: str, number: int, file: Path) -> str:
    cells = _fields(line)
    title = TITLES.get(cells[0].lower()) if cells else None
    if title is None or any(cells[1:]):
        raise GaitlabError(
            f"{file} line {number}: expected a Nexus section title "
            f"({', '.join(NEXUS_SECTION_TITLES)}) but found "
            f"'{clean_text(line[:60])}'; is this a Nexus CSV export?"
        )
    return title


def _section(title: str, lines: list[str], line: int, file: Path) -> Section:
    if len(lines) < 4:
        raise GaitlabError(
            f"{file} line {line}: the {title} section has {len(lines)} header lines, "
            "not the 4 or 5 Nexus writes (title, rate, names, components[, units])"
        )
    rate_hz = _rate(_fields(lines[1]), title, line + 1, file)
    names, components = _fields(lines[2]), _fields(lines[3])
    n_lead = _lead_count(components)
    if n_lead == 0:
        raise GaitlabError(
            f"{file} line {line + 3}: the {title} section's components start with "
            f"'{clean_text(components[0][:30]) if components else ''}', not Frame; "
            "re-export the trial from Nexus"
        )
    has_units = len(lines) > 4 and not _is_number(_fields(lines[4])[0] if lines[4] else "")
    units = _fields(lines[4]) if has_units else []
    first_data = 5 if has_units else 4
    rows = lines[first_data:]
    width = max(len(names), len(components), len(units)) - n_lead
    if len(rows) * max(width, 1) > MAX_SECTION_CELLS:
        raise GaitlabError(
            f"{file} line {line}: the {title} section has {len(rows)} rows of "
            f"{width} values, more than gaitlab reads ({MAX_SECTION_CELLS} values); "
            "export a shorter trial or fewer devices"
        )
    groups = _groups(names, components, units, n_lead, width)
    values, lead = _values(rows, n_lead, width, line + first_data, title, file)
    return Section(title, line, rate_hz, groups, lead, values)


def _rate(cells: list[str], title: str, number: int, file: Path) -> float:
    text = cells[0] if cells else ""
    if not _is_number(text):
        raise GaitlabError(
            f"{file} line {number}: the {title} rate '{clean_text(text[:30])}' is not a number"
        )
    rate_hz = float(text)
    if not (np.isfinite(rate_hz) and rate_hz > 0):
        raise GaitlabError(f"{file} line {number}: the {title} rate is {rate_hz} Hz; it must be > 0")
    return rate_hz


def _lead_count(components: list[str]) -> int:
    count = 0
    while count < min(len(components), 2) and components[count].lower() in LEAD_COMPONENTS:
        count += 1
    return count


def _groups(
    names: list[str], components: list[str], units: list[str], n_lead: int, width: int
) -> tuple[Group, ...]:
    def cell(row: list[str], j: int) -> str:
        return row[n_lead + j] if n_lead + j < len(row) else ""

    starts = [j for j in range(width) if cell(names, j)]
    last = max((j for j in range(width) if cell(components, j)), default=-1)
    groups = []
    for k, start in enumerate(starts):
        stop = starts[k + 1] if k + 1 < len(starts) else max(last + 1, start + 1)
        groups.append(
            Group(
                clean_text(cell(names, start)),
                start,
                tuple(cell(components, j) for j in range(start, stop)),
                tuple(cell(units, j) for j in range(start, stop)),
            )
        )
    return tuple(groups)


def _values(
    rows: list[str], n_lead: int, width: int, first_line: int, title: str, file: Path
) -> tuple[np.ndarray, tuple[float, ...]]:
    values = np.full((len(rows), max(width, 0)), np.nan)
    lead: tuple[float, ...] = ()
    for k, line in enumerate(rows):
        cells = line.split(",")
        numbers = cells[n_lead : n_lead + width]
        try:
            values[k, : len(numbers)] = [float(c) if c.strip() else np.nan for c in numbers]
            if k == 0:
                lead = tuple(float(c) if c.strip() else np.nan for c in cells[:n_lead])
        except ValueError:
            bad = next(c for c in cells[: n_lead + width] if c.strip() and not _is_number(c))
            raise GaitlabError(
                f"{file} line {first_line + k}: '{clean_text(bad.strip()[:30])}' in "
                f"the {title} section is not a number; fix or re-export the "
                "file"
            ) from None
    return values, lead


def _is_number(cell: str) -> bool:
    try:
        float(cell)
        return True
    except ValueError:
        return False
