"""Write a `Trial` as a C3D file that `read_c3d` (and ezc3d, Nexus, Mokka…) read back.

What is written:
    POINT            LABELS (+ LABELS2… past 255), DESCRIPTIONS (+ …2), UNITS, RATE; gaps: residual −1
    ANALOG           6 channels per plate, Force.Fx<k> … Moment.Mz<k>, float, SCALE 1, OFFSET 0,
                     GEN_SCALE 1, UNITS N / Nmm (N / Ncm, N / Nm when length_unit="cm", "m"); the analog rate must
                     be an integer multiple of the marker rate
    FORCE_PLATFORM   TYPE 2, USED, CHANNEL, CORNERS (the PlateRecord's, any orientation), ORIGIN 0
                     (so the channels' moments are already about the surface centre)
    EVENT            Nexus style: CONTEXTS Left/Right, LABELS "Foot Strike"/"Foot Off", TIMES
                     [minutes, seconds] (absolute: the file's first frame is frame 1, at 0 s)
    PROCESSING       Bodymass, Height, LLegLength, RLegLength (when known)

Plate channels (C3D type 2, formulas.md §5) are in the plate frame R = [x̂ ŷ ẑ] that ezc3d builds
from the corners (x̂ ∥ c1 − c2, ẑ ∥ x̂ × (c1 − c4), ŷ = ẑ × x̂). ezc3d reports R·F_channels as the
reaction on the body (see c3d_reader), so the channels hold F_ch = Rᵀ·(−force_N) and
M_ch = Rᵀ·(−moment_Nmm). A reader derives the COP and the free moment from F and M, so the
PlateRecord's `cop_mm` must agree with its moment: `moment_about_centre_Nmm` builds a consistent one.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import ezc3d
import numpy as np
from ezc3d import ezc3d as swig

from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.io.trial import PlateRecord, Trial

LABELS_PER_PARAMETER = 255  # a C3D dimension is one byte
KIND_LABELS = {"foot_contact": "Foot Strike", "toe_off": "Foot Off"}
MM_PER_UNIT = {"mm": 1.0, "cm": 10.0, "m": 1000.0}
MOMENT_UNITS = {1.0: "Nmm", 10.0: "Ncm", 1000.0: "Nm"}


def write_c3d(trial: Trial, path: str | os.PathLike[str], *, length_unit: str = "mm") -> None:
    """Write `trial` to `path` (see the module docstring for the layout); `length_unit` "mm", "cm"
    or "m" (POINT:UNITS of the markers and the plate corners)."""
    if length_unit not in MM_PER_UNIT:
        raise GaitlabError(f"length_unit must be 'mm', 'cm' or 'm', not '{length_unit}'")
    c3d = ezc3d.c3d()
    _write_points(c3d, trial, MM_PER_UNIT[length_unit], length_unit)
    _write_plates(c3d, trial, MM_PER_UNIT[length_unit])
    _write_events(c3d, trial)
    _write_subject(c3d, trial)
    target = Path(path)
    partial = target.with_name(target.name + ".partial.c3d")  # ezc3d insists on a .c3d name
    try:
        c3d.write(str(partial))
        if len(trial.marker_labels) > LABELS_PER_PARAMETER:
            _restore_first_descriptions(partial, _descriptions(trial)[:LABELS_PER_PARAMETER])
        os.replace(partial, target)
    except OSError as error:
        raise GaitlabError(f"cannot write {target}: {error.strerror}") from error
    finally:
        partial.unlink(missing_ok=True)


def moment_about_centre_Nmm(
    force_N: np.ndarray, cop_mm: np.ndarray, centre_mm: np.ndarray, free_moment_Nmm: np.ndarray | None = None
) -> np.ndarray:
    """(n, 3) moment about the plate's surface centre of a load `force_N` acting at `cop_mm`.

    M_centre = (COP − centre) × F + T, with T the free moment (along the plate normal) — the
    identity ezc3d inverts (COP = (−M_y, M_x)/F_z in the plate frame, formulas.md §5).
    """
    moment = np.cross(np.asarray(cop_mm) - np.asarray(centre_mm), np.asarray(force_N))
    return moment if free_moment_Nmm is None else moment + np.asarray(free_moment_Nmm)


def plate_rotation(corners: np.ndarray) -> np.ndarray:
    """(3, 3) R whose columns are the plate's x̂, ŷ, ẑ in lab axes, built from (4, 3) corners as ezc3d."""
    corners = np.asarray(corners, dtype=float)
    x_axis = corners[0] - corners[1]
    z_axis = np.cross(x_axis, corners[0] - corners[3])
    y_axis = np.cross(z_axis, x_axis)
    norms = [np.linalg.norm(axis) for axis in (x_axis, y_axis, z_axis)]
    if not all(np.isfinite(norm) and norm > 1e-9 for norm in norms):
        raise GaitlabError("a force plate's corners do not span a plane; give 4 distinct corners")
    return np.stack([axis / norm for axis, norm in zip((x_axis, y_axis, z_axis), norms, strict=True)], axis=1)


def _write_points(c3d: Any, trial: Trial, mm_per_unit: float, length_unit: str) -> None:
    point = c3d["parameters"]["POINT"]
    point["RATE"]["value"] = np.array([float(trial.marker_rate_hz)])
    point["UNITS"]["value"] = [length_unit]
    labels, descriptions = list(trial.marker_labels), _descriptions(trial)
    point["LABELS"]["value"] = labels[:LABELS_PER_PARAMETER]
    point["DESCRIPTIONS"]["value"] = descriptions[:LABELS_PER_PARAMETER]
    for k, start in enumerate(range(LABELS_PER_PARAMETER, len(labels), LABELS_PER_PARAMETER), 2):
        c3d.add_parameter("POINT", f"LABELS{k}", labels[start : start + LABELS_PER_PARAMETER])
        c3d.add_parameter("POINT", f"DESCRIPTIONS{k}", descriptions[start : start + LABELS_PER_PARAMETER])
    xyz = np.transpose(np.asarray(trial.markers_mm, dtype=float), (2, 1, 0)) / mm_per_unit
    gap = ~np.all(np.isfinite(xyz), axis=0)  # (n_markers, n_frames)
    points = np.ones((4,) + xyz.shape[1:])
    points[:3] = np.where(gap, 0.0, xyz)
    c3d["data"]["points"] = points
    c3d["data"]["meta_points"] = {
        "residuals": np.where(gap, -1.0, 0.0)[np.newaxis],
        "camera_masks": np.zeros((7,) + gap.shape, dtype=bool),
    }


def _descriptions(trial: Trial) -> list[str]:
    labels = trial.marker_labels
    return (list(trial.marker_descriptions) + [""] * len(labels))[: len(labels)]


def _restore_first_descriptions(path: Path, descriptions: list[str]) -> None:
    """ezc3d's writer blanks POINT:DESCRIPTIONS when there are more than 255 points; put it back."""
    c3d = swig.c3d(str(path))
    parameter = swig.Parameter("DESCRIPTIONS")
    parameter.set(swig.VecString(descriptions), [len(descriptions)])
    c3d.parameter("POINT", parameter)
    c3d.write(str(path), swig.WriteOptions(collapseStringMatrices=True, forceZeroBasedOnFrameCount=False))


def _write_plates(c3d: Any, trial: Trial, mm_per_unit: float) -> None:
    if not trial.plates:
        c3d["data"]["analogs"] = np.zeros((1, 0, 0))
        return
    n_samples = _samples_per_plate(trial)
    channels, corners = [], []
    for plate in trial.plates:
        if plate.corners_mm is None:
            raise GaitlabError(
                f"force plate {plate.index} has no corners; C3D needs them "
                "(FORCE_PLATFORM:CORNERS) to place the plate in the lab"
            )
        plate_corners = np.asarray(plate.corners_mm, dtype=np.float32).astype(float) / mm_per_unit
        channels.append(_plate_channels(plate, plate_rotation(plate_corners), mm_per_unit))
        corners.append(plate_corners.T)  # (3, 4)
    _set_analog(c3d, trial, np.concatenate(channels, axis=0), n_samples, mm_per_unit)
    n = len(trial.plates)
    group = c3d["parameters"]["FORCE_PLATFORM"]  # ezc3d's template holds these, typed
    group["USED"]["value"] = np.array([n], dtype=int)
    group["TYPE"]["value"] = np.full(n, 2, dtype=int)
    group["CHANNEL"]["value"] = np.arange(1, 6 * n + 1, dtype=int).reshape(n, 6).T
    group["CORNERS"]["value"] = np.stack(corners, axis=2)
    group["ORIGIN"]["value"] = np.zeros((3, n))


def _analog_rate_hz(trial: Trial) -> float:
    if not trial.analog_rate_hz:
        raise GaitlabError("the trial has force plates but no analog rate")
    return trial.analog_rate_hz


def _samples_per_plate(trial: Trial) -> int:
    analog_rate_hz = _analog_rate_hz(trial)
    ratio = analog_rate_hz / trial.marker_rate_hz
    if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
        raise GaitlabError(
            f"C3D needs the analog rate ({analog_rate_hz:g} Hz) to be a whole "
            f"multiple of the marker rate ({trial.marker_rate_hz:g} Hz)"
        )
    n_samples = trial.n_frames * round(ratio)
    for plate in trial.plates:
        if plate.force_N.shape != (n_samples, 3) or plate.moment_Nmm.shape != (n_samples, 3):
            raise GaitlabError(
                f"force plate {plate.index} has {len(plate.force_N)} samples; "
                f"{trial.n_frames} frames at this analog rate need {n_samples}"
            )
    return n_samples


def _plate_channels(plate: PlateRecord, rotation: np.ndarray, mm_per_unit: float) -> np.ndarray:
    """(6, n_analog) Fx Fy Fz Mx My Mz in the plate frame: reaction on the body (see module doc)."""
    force = -np.asarray(plate.force_N, dtype=float) @ rotation
    moment = -np.asarray(plate.moment_Nmm, dtype=float) @ rotation / mm_per_unit
    return np.nan_to_num(np.concatenate([force, moment], axis=1).T)


def _set_analog(c3d: Any, trial: Trial, channels: np.ndarray, n_samples: int, mm_per_unit: float) -> None:
    analog = c3d["parameters"]["ANALOG"]
    moment_unit = MOMENT_UNITS[mm_per_unit]
    labels, units = [], []
    for plate in trial.plates:
        labels += [f"Force.F{axis}{plate.index}" for axis in "xyz"]
        labels += [f"Moment.M{axis}{plate.index}" for axis in "xyz"]
        units += ["N"] * 3 + [moment_unit] * 3
    analog["RATE"]["value"] = np.array([float(_analog_rate_hz(trial))])
    analog["LABELS"]["value"] = labels
    analog["DESCRIPTIONS"]["value"] = [""] * len(labels)
    analog["UNITS"]["value"] = units
    analog["SCALE"]["value"] = np.ones(len(labels))
    analog["OFFSET"]["value"] = np.zeros(len(labels), dtype=int)
    analog["GEN_SCALE"]["value"] = np.array([1.0])
    c3d["data"]["analogs"] = channels.reshape(1, len(labels), n_samples)


def _write_events(c3d: Any, trial: Trial) -> None:
    if not trial.events:
        return
    n = len(trial.events)
    times = np.zeros((2, n))
    times[1] = [event.time_s for event in trial.events]  # minutes 0, seconds absolute
    c3d.add_parameter("EVENT", "USED", n)
    c3d.add_parameter("EVENT", "CONTEXTS", [event.side.capitalize() for event in trial.events])
    c3d.add_parameter("EVENT", "LABELS", [KIND_LABELS[event.kind] for event in trial.events])
    c3d.add_parameter("EVENT", "DESCRIPTIONS", [""] * n)
    c3d.add_parameter("EVENT", "SUBJECTS", [""] * n)
    c3d.add_parameter("EVENT", "TIMES", times)


def _write_subject(c3d: Any, trial: Trial) -> None:
    subject = trial.subject
    for name, value in (
        ("Bodymass", subject.mass_kg),
        ("Height", subject.height_mm),
        ("LLegLength", subject.leg_length_left_mm),
        ("RLegLength", subject.leg_length_right_mm),
    ):
        if value is not None:
            c3d.add_parameter("PROCESSING", name, np.array([float(value)]))
