"""The trial's own C3D with gaitlab's outputs added as points, angles, moments and powers.

    export_c3d(source_path, frames, kinds, target_path, events=())

Everything in the source file is kept (markers, analog channels, plates, events, Plug-in Gait
outputs); gaitlab's frame-by-frame outputs (`gaitlab.pipeline.clinical.frames.clinical_frames`,
labels `GL_…`) are appended to POINT, and their labels listed in POINT:ANGLES, POINT:MOMENTS,
POINT:POWERS, the parameters Nexus and Mokka read to sort points by type (ANGLE_UNITS deg,
MOMENT_UNITS Nmm/kg, POWER_UNITS W/kg are added only where the file has none: it has one unit per
type, and its own points keep theirs); each added point's description names its kind and unit;
joint centres are plain markers. Unknown samples are
written as invalid points (residual −1).

The trial's gait events (the ones its cycles and GL_ curves come from: foot strike and foot off
per side, `ExportEvent`) are written to the EVENT group as Vicon Nexus writes it and ezc3d, Mokka
and gaitlab's own reader read it: USED, CONTEXTS (Left/Right), LABELS (Foot Strike/Foot Off),
DESCRIPTIONS (what found it), SUBJECTS, ICON_IDS (1 strike, 2 off, as Nexus), GENERIC_FLAGS and
TIMES (2 × N: minutes, seconds, in the file's own time: the first frame's time added back). The
file's own events, if it had any, are kept unchanged in the group GL_FILE_EVENT (same parameters)
so nothing is lost and no program sees two sets of events.

The source file is opened with ezc3d in an isolated child process (`gaitlab.pipeline.isolation`:
ezc3d can crash or hang on a malformed file, shared/reference/README.md), which also writes the
result: to a temporary name, renamed into place, so a failure never leaves a half-written file.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import ezc3d
import numpy as np

from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.isolation import IsolatedFailure, run_isolated

TYPE_PARAMETERS = {
    "angle": ("ANGLES", "ANGLE_UNITS", "deg"),
    "moment": ("MOMENTS", "MOMENT_UNITS", "Nmm/kg"),
    "power": ("POWERS", "POWER_UNITS", "W/kg"),
}
MAX_LABELS = 255
EVENT_LABELS = {"foot_contact": ("Foot Strike", 1), "toe_off": ("Foot Off", 2)}  # label, Nexus icon
EVENT_SOURCES = {
    "force_plate": "a force plate",
    "kinematic": "marker kinematics",
    "file": "the file's events",
}
FILE_EVENT_GROUP = "GL_FILE_EVENT"


@dataclass(frozen=True)
class ExportEvent:
    """One gait event to write: side left/right, kind foot_contact/toe_off, time from the first
    frame (as `Trial.time_s` and the trial document count it), what found it (`EVENT_SOURCES`)."""

    side: str
    kind: str
    time_s: float
    source: str = ""


TIMEOUT_S = 120.0
MEMORY_BYTES = 2 << 30


def export_c3d(
    source_path: str | os.PathLike[str],
    frames: dict[str, np.ndarray],
    kinds: dict[str, str],
    target_path: str | os.PathLike[str],
    events: tuple[ExportEvent, ...] | list[ExportEvent] = (),
) -> Path:
    """Write `source_path` + `frames` ({label: (n_frames, 3)}) + `events` to `target_path` (module
    docstring)."""
    target = Path(target_path)
    if not target.parent.is_dir():
        raise GaitlabError(f"cannot write {target}: folder {target.parent} does not exist")
    temporary = target.with_name(f".{target.stem}.{os.getpid()}.tmp.c3d")  # ezc3d adds .c3d otherwise
    try:
        run_isolated(
            _write,
            (str(source_path), frames, kinds, str(temporary), tuple(events)),
            timeout_s=TIMEOUT_S,
            memory_bytes=MEMORY_BYTES,
        )
        os.replace(temporary, target)
    except IsolatedFailure as failure:
        raise GaitlabError(
            f"could not write the C3D export of {source_path} ({failure.kind}): the "
            "source file may be damaged; check it opens in Mokka or Nexus"
        ) from None
    finally:
        temporary.unlink(missing_ok=True)
    return target


def _write(job: tuple[str, dict[str, np.ndarray], dict[str, str], str, tuple[ExportEvent, ...]]) -> None:
    """In the child: read the source with ezc3d, append the points, write the events, write.
    `job`: (source path, frames, kinds, target path, events) as `export_c3d` takes them."""
    source, frames, kinds, target, events = job
    c3d = ezc3d.c3d(source)
    point = c3d["parameters"]["POINT"]
    labels = list(point["LABELS"]["value"])
    n_points, n_frames = c3d["data"]["points"].shape[1:]
    if n_points > MAX_LABELS - len(frames) or "LABELS2" in point:
        raise GaitlabError(
            f"{source} has {n_points} points; adding gaitlab's {len(frames)} would pass "
            f"{MAX_LABELS}, which this export does not support yet"
        )
    new = [label for label in frames if label not in labels]
    if len(new) != len(frames):
        raise GaitlabError(
            f"{source} already holds gaitlab outputs ({', '.join(sorted(set(frames) - set(new)))}); "
            "export the original file"
        )
    values = np.stack([np.asarray(frames[label], float)[:n_frames] for label in new], axis=1).T  # (3, k, n)
    gap = ~np.all(np.isfinite(values), axis=0)
    added = np.ones((4,) + gap.shape)
    added[:3] = np.where(gap, 0.0, values)
    c3d["data"]["points"] = np.concatenate([c3d["data"]["points"], added], axis=1)
    meta = c3d["data"]["meta_points"]
    meta["residuals"] = np.concatenate([meta["residuals"], np.where(gap, -1.0, 0.0)[np.newaxis]], axis=1)
    meta["camera_masks"] = np.concatenate(
        [meta["camera_masks"], np.zeros((7,) + gap.shape, dtype=bool)], axis=1
    )
    point["LABELS"]["value"] = labels + new
    descriptions = list(point.get("DESCRIPTIONS", {}).get("value", [])) + [""] * n_points
    units = {kind: unit for kind, (_, _, unit) in TYPE_PARAMETERS.items()} | {"marker": "mm"}
    point["DESCRIPTIONS"]["value"] = descriptions[:n_points] + [
        f"gaitlab {kinds[label]} ({units[kinds[label]]})" for label in new
    ]
    for kind, (group, unit_name, unit) in TYPE_PARAMETERS.items():
        listed = [label for label in new if kinds[label] == kind]
        if not listed:
            continue
        present = list(point[group]["value"]) if group in point else []
        _set(c3d, group, present + listed)
        if unit_name not in point:  # one unit per type: the file's own stays when it has one
            _set(c3d, unit_name, [unit])
    if events:
        _write_events(c3d, events)
    c3d.write(target)


EVENT_PARAMETERS = (
    "USED",
    "CONTEXTS",
    "LABELS",
    "DESCRIPTIONS",
    "SUBJECTS",
    "ICON_IDS",
    "GENERIC_FLAGS",
    "TIMES",
)


def _write_events(c3d: Any, events: tuple[ExportEvent, ...]) -> None:
    """`c3d`: an `ezc3d.c3d` (no stubs). The file's own EVENT parameters move to FILE_EVENT_GROUP."""
    parameters = c3d["parameters"]
    own = parameters.get("EVENT", {})
    for name in EVENT_PARAMETERS:
        if isinstance(own.get(name), dict) and "value" in own[name]:
            _add_parameter(c3d, FILE_EVENT_GROUP, name, own[name]["value"])
    rate_hz = float(np.ravel(parameters["POINT"]["RATE"]["value"])[0])
    offset_s = c3d["header"]["points"]["first_frame"] / rate_hz  # the reader subtracts the same
    ordered = sorted(events, key=lambda e: e.time_s)
    minutes, seconds = np.divmod(np.array([e.time_s + offset_s for e in ordered]), 60.0)
    names = parameters.get("SUBJECTS", {}).get("NAMES", {}).get("value", [])
    subject = str(names[0]) if len(names) else ""
    values: dict[str, Any] = {
        "USED": np.array([len(ordered)]),
        "CONTEXTS": [e.side.capitalize() for e in ordered],
        "LABELS": [EVENT_LABELS[e.kind][0] for e in ordered],
        "DESCRIPTIONS": [
            f"gaitlab: {EVENT_LABELS[e.kind][0].lower()} from {EVENT_SOURCES.get(e.source, 'gaitlab')}"
            for e in ordered
        ],
        "SUBJECTS": [subject] * len(ordered),
        "ICON_IDS": np.array([EVENT_LABELS[e.kind][1] for e in ordered]),
        "GENERIC_FLAGS": np.zeros(len(ordered), dtype=int),
        "TIMES": np.vstack([minutes, seconds]),
    }
    for name, value in values.items():
        if name in own:
            own[name]["value"] = value
        else:
            _add_parameter(c3d, "EVENT", name, value)


C3D_INT16 = 2  # a parameter's data type in the file (C3D User Guide ch. 3: -1 char, 1 byte, 2 int, 4 float)


def _add_parameter(c3d: Any, group: str, name: str, value: Any) -> None:
    """`c3d.add_parameter`, keeping integer arrays integers (ezc3d 1.7's `add_parameter` takes
    them only as floats: the parameter is added as floats, then typed int16 for the writer)."""
    if isinstance(value, np.ndarray) and np.issubdtype(value.dtype, np.integer):
        c3d.add_parameter(group, name, value.astype(float))
        c3d["parameters"][group][name]["type"] = C3D_INT16
        c3d["parameters"][group][name]["value"] = value
    else:
        c3d.add_parameter(group, name, value)


def _set(c3d: Any, name: str, values: list[str]) -> None:
    """`c3d`: an `ezc3d.c3d` (no stubs)."""
    point = c3d["parameters"]["POINT"]
    if name in point:
        point[name]["value"] = values
    else:
        c3d.add_parameter("POINT", name, values)
