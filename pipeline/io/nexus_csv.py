"""Vicon Nexus CSV export: reader and writer (grammar: ../shared/reference/formulas.md §5).

A file is a series of sections separated by a blank line (a line whose fields are all empty):

    Devices | Model Outputs | Trajectories | Joints | Segments     5-line header, then data rows:
        1  title                     (alone in the first column)
        2  rate in Hz                (Devices: the analog rate; the others: the marker rate)
        3  names                     each name in the first column of the group it labels, from
                                     column 3: `Subject:LASI`, `<device> #k - Force|Moment|CoP`
        4  components                `Frame,Sub Frame,X,Y,Z,...` or `Frame,Sub Frame,Fx,Fy,Fz,...`
        5  units                     `,,mm,mm,mm` / `,,N,N,N,N.mm,N.mm,N.mm,mm,mm,mm`
        rows `Frame,Sub Frame,values…`; an empty field is a gap (NaN)
    Events                           `Subject,Context,Name,Time (s),Description` then one row per
                                     event (Nexus style: Context Left/Right, Name Foot Strike/Foot Off)

How gaitlab stores a force plate (and how it reads one): per plate k three groups of the Devices
section, `Force Plate #k - Force` (Fx Fy Fz: the load ON the plate, lab axes, N), `- Moment`
(Mx My Mz: about the plate's surface centre, lab axes, N.mm) and `- CoP` (Cx Cy Cz: lab
coordinates, mm). Nexus CSV has no place for the plate corners: after a CSV read `corners_mm` and
`centre_mm` are None and `free_moment_Nmm` (which needs the centre) is NaN. Event times are
absolute, as in C3D and Nexus: the first trajectory row's Frame F0 is time 0 of the trial, so an
event at T s is at T − (F0 − 1)/rate in the `Trial`. The writer numbers frames from 1.
"""
from __future__ import annotations

import csv
import io
import os
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.io.sniff import NEXUS_SECTION_TITLES
from gaitlab.pipeline.io.trial import FileEvent, PlateRecord, Trial

SECTION_TITLES = NEXUS_SECTION_TITLES
PLATE_GROUP = re.compile(r"^(?P<device>.*?)\s*#\s*(?P<index>\d+)\s*-\s*(?P<quantity>Force|Moment|CoP)$",
                         re.IGNORECASE)
LENGTH_TO_MM = {"mm": 1.0, "cm": 10.0, "m": 1000.0}
MOMENT_TO_NMM = {"n.mm": 1.0, "nmm": 1.0, "n.m": 1000.0, "nm": 1000.0}
FORCE_TO_N = {"n": 1.0, "kn": 1000.0}
EVENT_KINDS = {"foot strike": "foot_contact", "foot off": "toe_off"}
KIND_NAMES = {"foot_contact": "Foot Strike", "toe_off": "Foot Off"}
PLATE_DEVICE = "Force Plate"


@dataclass(frozen=True)
class Section:
    """One 5-line-header section: rate, per-column names/components/units, values (n_rows, n_cols)."""

    title: str
    line: int                     # 1-based line number of the title
    rate_hz: float
    names: tuple[str, ...]        # name written at each column: a group starts there ('' if none)
    components: tuple[str, ...]
    units: tuple[str, ...]
    values: np.ndarray            # (n_rows, n_cols) float, NaN for empty fields


# --------------------------------------------------------------------------- reading

def read_nexus_csv(path: str | os.PathLike) -> Trial:
    """Read a Vicon Nexus CSV export (ours or Nexus's own) into a `Trial` (mm, N, N·mm, s)."""
    file = Path(path)
    rows = _rows(file)
    sections, events_rows = _split_sections(rows, file)
    trajectories = sections.get("Trajectories")
    if trajectories is None:
        raise GaitlabError(f"{file} has no Trajectories section; export the trial from Nexus "
                           "with 'Trajectories' ticked")
    if len(trajectories.values) == 0:
        raise GaitlabError(f"{file}: the Trajectories section (line {trajectories.line}) has no "
                           "data rows; export a trial with at least one frame")
    labels, markers_mm = _markers(trajectories, file)
    first_frame = trajectories.values[0, 0] if len(trajectories.values) else 1.0
    offset_s = (first_frame - 1.0) / trajectories.rate_hz if np.isfinite(first_frame) else 0.0
    devices = sections.get("Devices")
    plates = _plates(devices, file) if devices is not None else ()
    return Trial(
        source_format="vicon-csv",
        marker_rate_hz=trajectories.rate_hz,
        marker_labels=labels,
        marker_descriptions=("",) * len(labels),
        markers_mm=markers_mm,
        analog_rate_hz=devices.rate_hz if devices is not None else None,
        plates=plates,
        events=_events(events_rows, offset_s, file),
        warnings=(("force plates: the Nexus CSV carries no plate corners, so the free moment "
                   "is unknown (NaN)"),) if plates else (),
    )


def _rows(file: Path) -> list[list[str]]:
    try:
        text = file.read_bytes().decode("utf-8-sig")
    except UnicodeDecodeError:
        text = file.read_bytes().decode("latin-1")
    except OSError as error:
        raise GaitlabError(f"cannot read {file}: {error.strerror}") from error
    return [[cell.strip() for cell in row] for row in csv.reader(io.StringIO(text))]


def _split_sections(rows: list[list[str]], file: Path) -> tuple[dict[str, Section], list]:
    sections: dict[str, Section] = {}
    events: list[list[str]] = []
    i = 0
    while i < len(rows):
        if not any(rows[i]):
            i += 1
            continue
        title = rows[i][0]
        if title not in SECTION_TITLES or any(rows[i][1:]):
            raise GaitlabError(f"{file} line {i + 1}: expected a Nexus section title "
                               f"({', '.join(SECTION_TITLES)}) but found '{','.join(rows[i])[:60]}'; "
                               "is this a Nexus CSV export?")
        end = next((j for j in range(i + 1, len(rows)) if not any(rows[j])), len(rows))
        if title == "Events":
            events = rows[i + 2:end]
        else:
            sections[title] = _section(title, rows[i:end], i + 1, file)
        i = end
    return sections, events


def _section(title: str, rows: list[list[str]], line: int, file: Path) -> Section:
    if len(rows) < 5:
        raise GaitlabError(f"{file} line {line}: the {title} section has {len(rows)} header lines, "
                           "not the 5 Nexus writes (title, rate, names, components, units)")
    try:
        rate_hz = float(rows[1][0])
    except (ValueError, IndexError):
        raise GaitlabError(f"{file} line {line + 1}: the {title} rate '{_cell(rows[1], 0)}' "
                           "is not a number") from None
    if not rate_hz > 0:
        raise GaitlabError(f"{file} line {line + 1}: the {title} rate is {rate_hz} Hz; it must be > 0")
    width = max(len(row) for row in rows[2:5])
    names = tuple(_cell(rows[2], j) if j >= 2 else "" for j in range(width))
    components = tuple(_cell(rows[3], j) for j in range(width))
    units = tuple(_cell(rows[4], j) for j in range(width))
    values = _values(rows[5:], width, line + 5, title, file)
    return Section(title, line, rate_hz, names, components, units, values)


def _cell(row: list[str], j: int) -> str:
    return row[j] if j < len(row) else ""


def _values(rows: list[list[str]], width: int, first_line: int, title: str, file: Path) -> np.ndarray:
    padded = [(row + [""] * (width - len(row)))[:width] for row in rows]
    try:
        return np.array([[float(cell) if cell else np.nan for cell in row] for row in padded],
                        dtype=float).reshape(len(padded), width)
    except ValueError:
        for k, row in enumerate(padded):
            bad = next((c for c in row if c and not _is_number(c)), None)
            if bad is not None:
                raise GaitlabError(f"{file} line {first_line + k}: '{bad[:30]}' in the {title} "
                                   "section is not a number; fix or re-export the file") from None
        raise


def _is_number(cell: str) -> bool:
    try:
        float(cell)
        return True
    except ValueError:
        return False


def _markers(section: Section, file: Path) -> tuple[tuple[str, ...], np.ndarray]:
    """Trajectories → labels (as written) and (n_frames, n_markers, 3) mm."""
    starts = [j for j, name in enumerate(section.names) if name]
    labels, columns = [], []
    for j in starts:
        if j + 3 > len(section.names) or section.components[j:j + 3] != ("X", "Y", "Z"):
            raise GaitlabError(f"{file} line {section.line + 3}: trajectory '{section.names[j]}' "
                               "does not have X, Y, Z columns; re-export the trial from Nexus")
        scale = _unit_scale(section.units[j], LENGTH_TO_MM, "length", section, file)
        labels.append(section.names[j])
        columns.append(section.values[:, j:j + 3] * scale)
    if not labels:
        raise GaitlabError(f"{file}: the Trajectories section names no markers; "
                           "export the trial from Nexus with labelled trajectories")
    return tuple(labels), np.ascontiguousarray(np.stack(columns, axis=1))


def _unit_scale(unit: str, table: dict[str, float], what: str, section: Section, file: Path) -> float:
    key = unit.strip().lower()
    if key == "":
        return 1.0 if what != "length" else table["mm"]
    if key not in table:
        raise GaitlabError(f"{file} line {section.line + 4}: unit '{unit}' is not a {what} unit "
                           f"gaitlab knows ({', '.join(table)})")
    return table[key]


def _plates(section: Section, file: Path) -> tuple[PlateRecord, ...]:
    """Devices → PlateRecords from `<device> #k - Force|Moment|CoP` triplets (other devices ignored)."""
    groups: dict[int, dict[str, int]] = {}
    for j, name in enumerate(section.names):
        match = PLATE_GROUP.match(name) if name else None
        if match:
            groups.setdefault(int(match["index"]), {})[match["quantity"].lower()] = j
    plates = []
    for index in sorted(groups):
        missing = {"force", "moment", "cop"} - set(groups[index])
        if missing:
            raise GaitlabError(f"{file}: force plate #{index} lacks its {', '.join(sorted(missing))} "
                               "columns; export Force, Moment and CoP for every plate")
        plates.append(_plate(index, groups[index], section, file))
    return tuple(plates)


def _plate(index: int, columns: dict[str, int], section: Section, file: Path) -> PlateRecord:
    def triplet(quantity: str, table: dict[str, float], what: str) -> np.ndarray:
        j = columns[quantity]
        return section.values[:, j:j + 3] * _unit_scale(section.units[j], table, what, section, file)

    force_N = triplet("force", FORCE_TO_N, "force")
    return PlateRecord(index=index, force_N=force_N,
                       moment_Nmm=triplet("moment", MOMENT_TO_NMM, "moment"),
                       cop_mm=triplet("cop", LENGTH_TO_MM, "length"),
                       free_moment_Nmm=np.full_like(force_N, np.nan),
                       corners_mm=None, centre_mm=None)


def _events(rows: list[list[str]], offset_s: float, file: Path) -> tuple[FileEvent, ...]:
    """Events rows `Subject,Context,Name,Time (s)[,Description]` → FileEvents (others skipped)."""
    events = []
    for row in rows:
        context, name, time_text = _cell(row, 1).lower(), _cell(row, 2).lower(), _cell(row, 3)
        if context not in ("left", "right") or name not in EVENT_KINDS:
            continue
        if not _is_number(time_text):
            raise GaitlabError(f"{file}: event '{_cell(row, 2)}' has time '{time_text[:20]}', "
                               "not a number of seconds")
        events.append(FileEvent(side=context, kind=EVENT_KINDS[name],
                                time_s=float(time_text) - offset_s))
    return tuple(sorted(events, key=lambda event: event.time_s))


# --------------------------------------------------------------------------- writing

def write_nexus_csv(trial: Trial, path: str | os.PathLike, *, subject: str = "Subject",
                    length_unit: str = "mm") -> None:
    """Write `trial` as a Nexus-style CSV (Devices with the plates, Trajectories, Events).

    Labels that already carry a `Subject:` prefix are written as they are; others get `subject:`
    (with `subject=""` they are written bare, so that a read gives back exactly the same labels).
    `length_unit` ("mm" or "m") sets the unit of positions and CoP (moments then in N.mm or N.m).
    Values are written with `repr` (shortest exact form), so a read gives back the same floats.
    """
    if length_unit not in ("mm", "m"):
        raise GaitlabError(f"length_unit must be 'mm' or 'm', not '{length_unit}'")
    per_mm = 1.0 / LENGTH_TO_MM[length_unit]
    lines: list[str] = []
    if trial.plates:
        lines += _devices_lines(trial, per_mm, length_unit)
        lines.append("")
    lines += _trajectory_lines(trial, subject, per_mm, length_unit)
    if trial.events:
        lines += ["", "Events", "Subject,Context,Name,Time (s),Description"]
        lines += [_csv_line([subject, event.side.capitalize(), KIND_NAMES[event.kind],
                             repr(event.time_s), ""]) for event in trial.events]
    Path(path).write_text("\n".join(lines) + "\n", encoding="utf-8")


def _devices_lines(trial: Trial, per_mm: float, length_unit: str) -> list[str]:
    if not trial.analog_rate_hz:
        raise GaitlabError("the trial has force plates but no analog rate; cannot write Devices")
    moment_unit = "N.mm" if length_unit == "mm" else "N.m"
    names, components, units, blocks = ["", ""], ["Frame", "Sub Frame"], ["", ""], []
    for plate in trial.plates:
        for quantity, letters, unit, data in (
                ("Force", "F", "N", plate.force_N),
                ("Moment", "M", moment_unit, plate.moment_Nmm * per_mm),
                ("CoP", "C", length_unit, plate.cop_mm * per_mm)):
            names += [f"{PLATE_DEVICE} #{plate.index} - {quantity}", "", ""]
            components += [letters + axis for axis in "xyz"]
            units += [unit] * 3
            blocks.append(np.asarray(data, dtype=float))
    values = np.concatenate(blocks, axis=1)
    frames = _analog_frames(len(values), trial.analog_rate_hz, trial.marker_rate_hz)
    header = ["Devices", repr(float(trial.analog_rate_hz)), ",".join(names), ",".join(components),
              ",".join(units)]
    return header + [f"{frame},{sub}," + _row(row) for (frame, sub), row in zip(frames, values)]


def _analog_frames(n_samples: int, analog_rate_hz: float, marker_rate_hz: float) -> list[tuple]:
    """(Frame, Sub Frame) of each analog sample: Frame counts marker frames from 1."""
    frame = 1 + np.floor(np.arange(n_samples) * marker_rate_hz / analog_rate_hz + 1e-9).astype(int)
    starts = np.searchsorted(frame, frame)
    return list(zip(frame.tolist(), (np.arange(n_samples) - starts).tolist()))


def _trajectory_lines(trial: Trial, subject: str, per_mm: float, length_unit: str) -> list[str]:
    labels = [label if ":" in label or not subject else f"{subject}:{label}"
              for label in trial.marker_labels]
    blank = [k + 1 for k, label in enumerate(trial.marker_labels) if not label.strip()]
    if blank:
        raise GaitlabError(f"markers {blank[:5]} have no label; a Nexus CSV names every trajectory: "
                           "label them before writing")
    names = ["", ""] + [cell for label in labels for cell in (label, "", "")]
    n_markers = len(labels)
    header = ["Trajectories", repr(float(trial.marker_rate_hz)), _csv_line(names),
              ",".join(["Frame", "Sub Frame"] + ["X", "Y", "Z"] * n_markers),
              ",".join(["", ""] + [length_unit] * (3 * n_markers))]
    flat = np.asarray(trial.markers_mm, dtype=float).reshape(trial.n_frames, 3 * n_markers) * per_mm
    return header + [f"{k + 1},," + _row(row) for k, row in enumerate(flat)]


def _csv_line(cells: list[str]) -> str:
    """One CSV line, quoting cells that hold a comma or a quote (as the reader's csv module expects)."""
    buffer = io.StringIO()
    csv.writer(buffer, lineterminator="").writerow(cells)
    return buffer.getvalue()


def _row(values: np.ndarray) -> str:
    return ",".join("" if value != value else repr(value) for value in values.tolist())
