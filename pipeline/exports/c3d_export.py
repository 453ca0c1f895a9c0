"""The trial's own C3D with gaitlab's outputs added as points, angles, moments and powers.

    export_c3d(source_path, frames, kinds, target_path)

Everything in the source file is kept (markers, analog channels, plates, events, Plug-in Gait
outputs); gaitlab's frame-by-frame outputs (`gaitlab.pipeline.clinical.frames.clinical_frames`,
labels `GL_…`) are appended to POINT, and their labels listed in POINT:ANGLES, POINT:MOMENTS,
POINT:POWERS, the parameters Nexus and Mokka read to sort points by type (ANGLE_UNITS deg,
MOMENT_UNITS Nmm/kg, POWER_UNITS W/kg are added only where the file has none: it has one unit per
type, and its own points keep theirs); each added point's description names its kind and unit;
joint centres are plain markers. Unknown samples are
written as invalid points (residual −1).

The source file is opened with ezc3d in an isolated child process (`gaitlab.pipeline.isolation`:
ezc3d can crash or hang on a malformed file, shared/reference/README.md), which also writes the
result: to a temporary name, renamed into place, so a failure never leaves a half-written file.
"""

from __future__ import annotations

import os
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
TIMEOUT_S = 120.0
MEMORY_BYTES = 2 << 30


def export_c3d(
    source_path: str | os.PathLike[str],
    frames: dict[str, np.ndarray],
    kinds: dict[str, str],
    target_path: str | os.PathLike[str],
) -> Path:
    """Write `source_path` + `frames` ({label: (n_frames, 3)}) to `target_path` (module docstring)."""
    target = Path(target_path)
    if not target.parent.is_dir():
        raise GaitlabError(f"cannot write {target}: folder {target.parent} does not exist")
    temporary = target.with_name(f".{target.stem}.{os.getpid()}.tmp.c3d")  # ezc3d adds .c3d otherwise
    try:
        run_isolated(
            _write,
            (str(source_path), frames, kinds, str(temporary)),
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


def _write(job: tuple[str, dict[str, np.ndarray], dict[str, str], str]) -> None:
    """In the child: read the source with ezc3d, append the points, write. `job`: (source path,
    frames, kinds, target path) as `export_c3d` takes them."""
    source, frames, kinds, target = job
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
    c3d.write(target)


def _set(c3d: Any, name: str, values: list[str]) -> None:
    """`c3d`: an `ezc3d.c3d` (no stubs)."""
    point = c3d["parameters"]["POINT"]
    if name in point:
        point[name]["value"] = values
    else:
        c3d.add_parameter("POINT", name, values)
