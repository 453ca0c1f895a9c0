"""Vicon Nexus CSV export: reader and writer (grammar: `io.nexus_sections`, formulas.md §5).

What the reader takes, from Nexus 2 and Nexus 1.x exports alike:
- Trajectories: every group whose components are X Y Z (a marker; `Subject:` prefix kept).
  Everything else there is skipped with ONE note per kind: magnitude blocks (`| Subject:LASI |`,
  `Magnitude( X )`), the `Trajectory Count` column, and any other component kind.
- Devices: per plate k the groups `<device> #k - Force` (Fx Fy Fz: the load ON the plate, lab axes,
  N), `- Moment` (Mx My Mz: about the plate's surface centre, N.mm) and `- CoP` (Cx Cy Cz: lab, mm).
  `Combined Force/Moment/CoP` blocks and other devices (EMG, accelerometers…) are skipped, one note
  each kind; a plate missing one of its three groups is skipped with a note.
- Events: `Subject,Context,Name,Time (s),Description`, names as `io.event_labels` reads them.
- Model Outputs, Joints, Segments: skipped (gaitlab computes its own), one note each.

Nexus CSV has no place for the plate corners: after a CSV read `corners_mm` and `centre_mm` are
None and `free_moment_Nmm` (which needs the centre) is NaN. Event times are absolute, as in C3D
and Nexus: the first trajectory row's Frame F0 is time 0 of the trial, so an event at T s is at
T − (F0 − 1)/rate in the `Trial`. The writer numbers frames from 1.
"""

from __future__ import annotations

import csv
import io
import os
import re
from pathlib import Path

import numpy as np

from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.io.event_labels import file_event
from gaitlab.pipeline.io.nexus_sections import Group, Section, split_sections
from gaitlab.pipeline.io.text import clean_text
from gaitlab.pipeline.io.trial import FileEvent, PlateRecord, Trial

PLATE_GROUP = re.compile(
    r"^(?P<device>.*?)\s*#\s*(?P<index>\d+)\s*-\s*(?P<quantity>Force|Moment|CoP)$", re.IGNORECASE
)
COMBINED_GROUP = re.compile(r"^combined\s+(force|moment|cop)\b", re.IGNORECASE)
LENGTH_TO_MM = {"mm": 1.0, "cm": 10.0, "m": 1000.0}
MOMENT_TO_NMM = {"n.mm": 1.0, "nmm": 1.0, "n·mm": 1.0, "n.m": 1000.0, "nm": 1000.0, "n·m": 1000.0}
FORCE_TO_N = {"n": 1.0, "kn": 1000.0}
KIND_NAMES = {"foot_contact": "Foot Strike", "toe_off": "Foot Off"}
PLATE_DEVICE = "Force Plate"
MAX_FILE_BYTES = 1024**3
SKIPPED_SECTIONS = ("Model Outputs", "Joints", "Segments")


# --------------------------------------------------------------------------- reading


def read_nexus_csv(path: str | os.PathLike[str]) -> Trial:
    """Read a Vicon Nexus CSV export (ours or Nexus's own) into a `Trial` (mm, N, N·mm, s)."""
    file = Path(path)
    sections, events_rows = split_sections(_text(file), file)
    trajectories = sections.get("Trajectories")
    if trajectories is None:
        raise GaitlabError(
            f"{file} has no Trajectories section; export the trial from Nexus with 'Trajectories' ticked"
        )
    if len(trajectories.values) == 0:
        raise GaitlabError(
            f"{file}: the Trajectories section (line {trajectories.line}) has no "
            "data rows; export a trial with at least one frame"
        )
    notes: list[str] = []
    labels, markers_mm = _markers(trajectories, file, notes)
    first_frame = trajectories.lead[0] if trajectories.lead else 1.0
    offset_s = (first_frame - 1.0) / trajectories.rate_hz if np.isfinite(first_frame) else 0.0
    devices = sections.get("Devices")
    plates = _plates(devices, file, notes) if devices is not None else ()
    notes += [
        f"Nexus CSV: the {title} section was skipped (gaitlab computes its own)"
        for title in SKIPPED_SECTIONS
        if title in sections
    ]
    if plates:
        notes.append(
            "force plates: the Nexus CSV carries no plate corners, so the free moment is unknown (NaN)"
        )
    return Trial(
        source_format="vicon-csv",
        marker_rate_hz=trajectories.rate_hz,
        marker_labels=labels,
        marker_descriptions=("",) * len(labels),
        markers_mm=markers_mm,
        analog_rate_hz=devices.rate_hz if devices is not None else None,
        plates=plates,
        events=_events(events_rows, offset_s, file, notes),
        warnings=tuple(notes),
    )


def _text(file: Path) -> str:
    """The file's text: UTF-8 (BOM dropped), else Windows-1252/Latin-1 (Windows Nexus)."""
    try:
        if file.stat().st_size > MAX_FILE_BYTES:
            raise GaitlabError(
                f"{file} is larger than {MAX_FILE_BYTES // 1024**2} MB, more than "
                "any Nexus trial export; export a shorter trial"
            )
        raw = file.read_bytes()
    except OSError as error:
        raise GaitlabError(f"cannot read {file}: {error.strerror}") from error
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        return raw.decode("cp1252", errors="replace")


def _markers(section: Section, file: Path, notes: list[str]) -> tuple[tuple[str, ...], np.ndarray]:
    """Trajectories → labels (as written) and (n_frames, n_markers, 3) mm; other groups noted."""
    labels, columns = [], []
    skipped: dict[str, list[str]] = {}
    for group in section.groups:
        kind = _trajectory_kind(group)
        if kind != "marker":
            skipped.setdefault(kind, []).append(group.name)
            continue
        scale = _unit_scale(group.units[0] if group.units else "", LENGTH_TO_MM, "length", section, file)
        labels.append(group.name)
        columns.append(section.block(group) * scale)
    for kind, names in skipped.items():
        notes.append(f"Nexus CSV Trajectories: {len(names)} {kind} skipped (e.g. '{names[0][:40]}')")
    if not labels:
        raise GaitlabError(
            f"{file}: the Trajectories section names no markers with X, Y, Z "
            "columns; export the trial from Nexus with labelled trajectories"
        )
    return tuple(labels), np.ascontiguousarray(np.stack(columns, axis=1))


def _trajectory_kind(group: Group) -> str:
    components = tuple(c.lower() for c in group.components if c)
    if components == ("x", "y", "z") and not group.name.startswith("|"):
        return "marker"
    if "count" in group.name.lower():
        return "trajectory-count column(s)"
    if group.name.startswith("|") or any(c.startswith("magnitude") for c in components):
        return "magnitude block(s)"
    return f"block(s) with components {' '.join(group.components)[:40]}"


def _unit_scale(unit: str, table: dict[str, float], what: str, section: Section, file: Path) -> float:
    key = unit.strip().lower()
    if key == "":
        return 1.0 if what != "length" else table["mm"]
    if key not in table:
        raise GaitlabError(
            f"{file} line {section.line + 4}: unit '{clean_text(unit[:20])}' is not "
            f"a {what} unit gaitlab knows ({', '.join(table)})"
        )
    return table[key]


def _plates(section: Section, file: Path, notes: list[str]) -> tuple[PlateRecord, ...]:
    """Devices → PlateRecords from `<device> #k - Force|Moment|CoP` triplets (module docstring)."""
    found: dict[int, dict[str, Group]] = {}
    combined, others = [], []
    for group in section.groups:
        match = PLATE_GROUP.match(group.name)
        if COMBINED_GROUP.match(group.name):
            combined.append(group.name)
        elif match:
            found.setdefault(int(match["index"]), {})[match["quantity"].lower()] = group
        else:
            others.append(group.name)
    if combined:
        notes.append(
            f"Nexus CSV Devices: {len(combined)} Combined Force/Moment/CoP block(s) "
            "skipped (each plate is read on its own)"
        )
    if others:
        notes.append(
            f"Nexus CSV Devices: {len(others)} other device block(s) skipped (e.g. '{others[0][:40]}')"
        )
    plates = []
    for index in sorted(found):
        missing = {"force", "moment", "cop"} - set(found[index])
        if missing:
            notes.append(
                f"Nexus CSV Devices: force plate #{index} skipped: it lacks its "
                f"{', '.join(sorted(missing))} columns (export Force, Moment and CoP)"
            )
            continue
        plates.append(_plate(index, found[index], section, file))
    return tuple(plates)


def _plate(index: int, groups: dict[str, Group], section: Section, file: Path) -> PlateRecord:
    def triplet(quantity: str, table: dict[str, float], what: str) -> np.ndarray:
        group = groups[quantity]
        unit = group.units[0] if group.units else ""
        return section.block(group) * _unit_scale(unit, table, what, section, file)

    force_N = triplet("force", FORCE_TO_N, "force")
    return PlateRecord(
        index=index,
        force_N=force_N,
        moment_Nmm=triplet("moment", MOMENT_TO_NMM, "moment"),
        cop_mm=triplet("cop", LENGTH_TO_MM, "length"),
        free_moment_Nmm=np.full_like(force_N, np.nan),
        corners_mm=None,
        centre_mm=None,
    )


def _events(rows: list[list[str]], offset_s: float, file: Path, notes: list[str]) -> tuple[FileEvent, ...]:
    """Events rows `Subject,Context,Name,Time (s)[,Description]` → FileEvents (others noted)."""
    events, skipped = [], []
    for row in rows:
        context, name, time_text = (clean_text(row[k]) if k < len(row) else "" for k in (1, 2, 3))
        found = file_event(name, context)
        if found is None:
            skipped.append(f"{context} {name}".strip() or "unnamed")
            continue
        try:
            time_s = float(time_text)
        except ValueError:
            raise GaitlabError(
                f"{file}: event '{name[:30]}' has time '{time_text[:20]}', not a number of seconds"
            ) from None
        events.append(FileEvent(side=found[0], kind=found[1], time_s=time_s - offset_s))
    if skipped:
        notes.append(
            f"{len(skipped)} file events skipped (not a foot contact or toe-off of one "
            f"side): {', '.join(sorted(set(skipped)))[:200]}"
        )
    return tuple(sorted(events, key=lambda event: event.time_s))


# --------------------------------------------------------------------------- writing


def write_nexus_csv(
    trial: Trial, path: str | os.PathLike[str], *, subject: str = "Subject", length_unit: str = "mm"
) -> None:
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
        lines += [
            _csv_line([subject, event.side.capitalize(), KIND_NAMES[event.kind], repr(event.time_s), ""])
            for event in trial.events
        ]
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
            ("CoP", "C", length_unit, plate.cop_mm * per_mm),
        ):
            names += [f"{PLATE_DEVICE} #{plate.index} - {quantity}", "", ""]
            components += [letters + axis for axis in "xyz"]
            units += [unit] * 3
            blocks.append(np.asarray(data, dtype=float))
    values = np.concatenate(blocks, axis=1)
    frames = _analog_frames(len(values), trial.analog_rate_hz, trial.marker_rate_hz)
    header = [
        "Devices",
        repr(float(trial.analog_rate_hz)),
        ",".join(names),
        ",".join(components),
        ",".join(units),
    ]
    return header + [f"{frame},{sub}," + _row(row) for (frame, sub), row in zip(frames, values, strict=True)]


def _analog_frames(n_samples: int, analog_rate_hz: float, marker_rate_hz: float) -> list[tuple[int, int]]:
    """(Frame, Sub Frame) of each analog sample: Frame counts marker frames from 1."""
    frame = 1 + np.floor(np.arange(n_samples) * marker_rate_hz / analog_rate_hz + 1e-9).astype(int)
    starts = np.searchsorted(frame, frame)
    return list(zip(frame.tolist(), (np.arange(n_samples) - starts).tolist(), strict=True))


def _trajectory_lines(trial: Trial, subject: str, per_mm: float, length_unit: str) -> list[str]:
    labels = [label if ":" in label or not subject else f"{subject}:{label}" for label in trial.marker_labels]
    blank = [k + 1 for k, label in enumerate(trial.marker_labels) if not label.strip()]
    if blank:
        raise GaitlabError(
            f"markers {blank[:5]} have no label; a Nexus CSV names every trajectory: "
            "label them before writing"
        )
    names = ["", ""] + [cell for label in labels for cell in (label, "", "")]
    n_markers = len(labels)
    header = [
        "Trajectories",
        repr(float(trial.marker_rate_hz)),
        _csv_line(names),
        ",".join(["Frame", "Sub Frame"] + ["X", "Y", "Z"] * n_markers),
        ",".join(["", ""] + [length_unit] * (3 * n_markers)),
    ]
    flat = np.asarray(trial.markers_mm, dtype=float).reshape(trial.n_frames, 3 * n_markers) * per_mm
    return header + [f"{k + 1},," + _row(row) for k, row in enumerate(flat)]


def _csv_line(cells: list[str]) -> str:
    """One CSV line, quoting cells that hold a comma or a quote (as the reader's csv module expects)."""
    buffer = io.StringIO()
    csv.writer(buffer, lineterminator="").writerow(cells)
    return buffer.getvalue()


def _row(values: np.ndarray) -> str:
    return ",".join("" if np.isnan(value) else repr(value) for value in values.tolist())
