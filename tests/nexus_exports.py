"""Nexus CSV exports written the way Vicon Nexus writes them, from a real trial (test fixtures).

    write_nexus2_export(trial, path)    Nexus 2.x: Devices (per-plate Force/Moment/CoP blocks with
                                        the vendor's device name, Combined Force/Moment/CoP blocks,
                                        an EMG device), Joints (RX RY RZ TX TY TZ), Model Outputs
                                        (X Y Z angles and a one-component `R`), Segments,
                                        Trajectories (a `Trajectory Count` column, X Y Z per marker
                                        followed by velocity X' Y' Z' and `| Subject:LASI |`
                                        `Magnitude( X )` blocks), Events; every line padded with
                                        trailing commas to the widest section, CRLF line ends
    write_nexus1_export(trial, path)    Nexus 1.x: capital section titles, Trajectories first, no
                                        Sub Frame column, `Field #`, no units row in Trajectories

The marker positions and plate channels are the trial's own (written with repr, so a read gives
back the same floats); the extra blocks hold values derived from them (they must be skipped).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from gaitlab.pipeline.io.trial import Trial

SUBJECT = "Subject"
DEVICE = "Imported AMTI OR6 Series Force Plate"


def _cells(values) -> list[str]:
    return ["" if np.isnan(v) else repr(float(v)) for v in values]


def _frames(trial: Trial, n_rows: int, rate_hz: float) -> list[tuple[int, int]]:
    per_frame = max(round(rate_hz / trial.marker_rate_hz), 1)
    return [(1 + k // per_frame, k % per_frame) for k in range(n_rows)]


def _section(title: str, rate_hz: float, names, components, units, rows) -> list[list[str]]:
    header = [[title], [repr(float(rate_hz))], names, components]
    return header + ([units] if units is not None else []) + rows


def _devices(trial: Trial, sub_frame: bool) -> list[list[str]]:
    lead = ["Frame", "Sub Frame"] if sub_frame else ["Frame"]
    names, comps, units, blocks = [""] * len(lead), list(lead), [""] * len(lead), []
    for plate in trial.plates:
        for quantity, letters, unit, data in (
            ("Force", "F", "N", plate.force_N),
            ("Moment", "M", "N.mm", plate.moment_Nmm),
            ("CoP", "C", "mm", plate.cop_mm),
        ):
            names += [f"{DEVICE} #{plate.index} - {quantity}", "", ""]
            comps += [letters + axis for axis in "xyz"]
            units += [unit] * 3
            blocks.append(np.asarray(data, float))
    total = sum(np.nan_to_num(p.force_N) for p in trial.plates)
    for quantity, letters, unit, data in (
        ("Combined Force", "F", "N", total),
        ("Combined Moment", "M", "N.mm", total * 10.0),
        ("Combined CoP", "C", "mm", total * 0.5),
    ):
        names += [quantity, "", ""]
        comps += [letters + axis for axis in "xyz"]
        units += [unit] * 3
        blocks.append(data)
    names += ["EMG2000 - Voltage", ""]
    comps += ["L_RF", "R_RF"]
    units += ["V", "V"]
    blocks.append(np.full((len(total), 2), 0.001))
    values = np.concatenate(blocks, axis=1)
    rows = [
        [str(f)] + ([str(s)] if sub_frame else []) + _cells(row)
        for (f, s), row in zip(_frames(trial, len(values), trial.analog_rate_hz), values, strict=True)
    ]
    if not sub_frame:
        rows = [[str(k + 1)] + row[1:] for k, row in enumerate(rows)]
    return _section("Devices", trial.analog_rate_hz, names, comps, units, rows)


def _kinematic_section(title: str, trial: Trial, blocks) -> list[list[str]]:
    """A section of derived blocks: [(name, components, unit, (n_frames, k) values)]."""
    names, comps, units, columns = ["", ""], ["Frame", "Sub Frame"], ["", ""], []
    for name, components, unit, values in blocks:
        names += [name] + [""] * (len(components) - 1)
        comps += list(components)
        units += [unit] * len(components)
        columns.append(values)
    values = np.concatenate(columns, axis=1)
    rows = [[str(k + 1), "0"] + _cells(row) for k, row in enumerate(values)]
    return _section(title, trial.marker_rate_hz, names, comps, units, rows)


def _trajectories2(trial: Trial) -> list[list[str]]:
    names, comps, units = ["", "", "Trajectory Count"], ["Frame", "Sub Frame", "Count"], ["", "", ""]
    columns = [np.isfinite(trial.markers_mm[:, :, 0]).sum(axis=1, keepdims=True).astype(float)]
    rate = trial.marker_rate_hz
    for k, label in enumerate(trial.marker_labels):
        name = label if ":" in label else f"{SUBJECT}:{label}"
        xyz = trial.markers_mm[:, k, :]
        velocity = np.gradient(xyz, axis=0) * rate if len(xyz) > 1 else np.zeros_like(xyz)
        names += [name, "", "", name, "", "", f"| {name} |"]
        comps += ["X", "Y", "Z", "X'", "Y'", "Z'", "Magnitude( X )"]
        units += ["mm"] * 3 + ["mm/s"] * 3 + ["mm"]
        columns += [xyz, velocity, np.linalg.norm(xyz, axis=1, keepdims=True)]
    values = np.concatenate(columns, axis=1)
    rows = [[str(k + 1), "0"] + _cells(row) for k, row in enumerate(values)]
    return _section("Trajectories", rate, names, comps, units, rows)


def _events(trial: Trial, frame_offset_s: float = 0.0) -> list[list[str]]:
    rows = [["Events"], ["Subject", "Context", "Name", "Time (s)", "Description"]]
    words = {"foot_contact": "Foot Strike", "toe_off": "Foot Off"}
    for event in trial.events:
        rows.append(
            [
                SUBJECT,
                event.side.capitalize(),
                words[event.kind],
                repr(event.time_s + frame_offset_s),
                "The instant the foot touches, or leaves",
            ]
        )
    rows.append([SUBJECT, "General", "Event", "0.1", ""])
    return rows


def _write(path: Path, sections: list[list[list[str]]], pad: bool, newline: str) -> None:
    width = max(len(row) for section in sections for row in section) if pad else 0
    lines = []
    for k, section in enumerate(sections):
        if k:
            lines.append("," * (width - 1) if pad else "")
        for row in section:
            cells = [f'"{c}"' if "," in c else c for c in row]
            lines.append(",".join(cells + [""] * (width - len(cells))))
    Path(path).write_bytes((newline.join(lines) + newline).encode("utf-8"))


def write_nexus2_export(trial: Trial, path: Path) -> None:
    n = trial.n_frames
    pelvis = np.nan_to_num(trial.markers_mm).mean(axis=1)
    joints = [
        (
            f"{SUBJECT}:LHip",
            ("RX", "RY", "RZ", "TX", "TY", "TZ"),
            "deg",
            np.concatenate([np.zeros((n, 3)), pelvis], axis=1),
        ),
        (f"{SUBJECT}:LKnee", ("R",), "deg", np.full((n, 1), 5.0)),
    ]
    outputs = [
        (f"{SUBJECT}:LKneeAngles", ("X", "Y", "Z"), "deg", np.full((n, 3), 10.0)),
        (f"{SUBJECT}:Bodymass", ("R",), "kg", np.full((n, 1), 70.0)),
    ]
    segments = [
        (
            f"{SUBJECT}:Pelvis",
            ("RX", "RY", "RZ", "TX", "TY", "TZ"),
            "deg",
            np.concatenate([np.zeros((n, 3)), pelvis], axis=1),
        )
    ]
    sections = ([_devices(trial, sub_frame=True)] if trial.plates else []) + [
        _kinematic_section("Joints", trial, joints),
        _kinematic_section("Model Outputs", trial, outputs),
        _kinematic_section("Segments", trial, segments),
        _trajectories2(trial),
        _events(trial),
    ]
    _write(path, sections, pad=True, newline="\r\n")


def write_nexus1_export(trial: Trial, path: Path) -> None:
    names, comps = [""], ["Field #"]
    for label in trial.marker_labels:
        names += [label if ":" in label else f"{SUBJECT}:{label}", "", ""]
        comps += ["X", "Y", "Z"]
    flat = trial.markers_mm.reshape(trial.n_frames, -1)
    rows = [[str(k + 1)] + _cells(row) for k, row in enumerate(flat)]
    trajectories = _section("TRAJECTORIES", trial.marker_rate_hz, names, comps, None, rows)
    devices = _devices(trial, sub_frame=False)
    devices[0] = ["DEVICES"]
    sections = [trajectories] + ([devices] if trial.plates else []) + [_events(trial)]
    _write(path, sections, pad=False, newline="\n")
