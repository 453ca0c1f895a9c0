"""Read a C3D file into the format-blind `Trial` (trusting, in-process; see `c3d_guard` for untrusted files).

The work is split in two so that the risky part can run in a child process:

    read_c3d_raw(path) -> dict      ezc3d reads the file (this is what can crash or hang on a bad file);
                                    returns plain NumPy arrays and strings only (cheap to pickle)
    trial_from_raw(raw) -> Trial    pure Python/NumPy conversion to the `Trial` conventions

ezc3d's force-platform extraction (`extract_forceplat_data=True`; ezc3d src/modules/ForcePlatforms.cpp,
formulas.md §5) gives, per plate and per analog sample, in LAB axes:
    force              R · F_channels          — the channels' force rotated to the lab; on every real file
                                                 here (Nexus 1.4, Nexus 2.12, Qualisys, Workstation) its
                                                 vertical component is POSITIVE under a standing foot, i.e.
                                                 it is the reaction ON THE BODY, so load on the plate = −force
    moment             R · (M_o + F × o)       — about the plate surface centre (o = ORIGIN, z made < 0)
    center_of_pressure R · (−M_y/F_z, M_x/F_z, 0) + mean(corners)   — lab position, position units
    Tz                 R · (M_s + F × COP)     — moment about the COP: only the plate-normal component
                                                 is non-zero (the free moment)
with position in POINT:UNITS and moments in (force unit)·(position unit). `trial_from_raw` negates
force, moment and Tz (PlateRecord holds the load ON the plate) and converts lengths to mm.
"""

from __future__ import annotations

import os
from typing import Any

import ezc3d
import numpy as np
from ezc3d import ezc3d as swig

from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.io.event_labels import file_event
from gaitlab.pipeline.io.plate_units import volt_plate_warnings
from gaitlab.pipeline.io.text import clean_text
from gaitlab.pipeline.io.trial import FileEvent, PlateRecord, SubjectParameters, Trial

PLATFORM_ARRAYS = ("force", "moment", "center_of_pressure", "Tz", "corners", "origin")
PLATFORM_UNITS = ("unit_force", "unit_moment", "unit_position")
MODEL_OUTPUT_GROUPS = ("ANGLES", "FORCES", "MOMENTS", "POWERS", "MODELED_MARKERS")
LENGTH_TO_MM = {"mm": 1.0, "cm": 10.0, "m": 1000.0, "dm": 100.0}


def read_c3d(path: str | os.PathLike[str]) -> Trial:
    """Read a C3D trial in this process (trust the file: ezc3d may crash on a malformed one)."""
    return trial_from_raw(read_c3d_raw(path))


def read_c3d_raw(path: str | os.PathLike[str]) -> dict[str, Any]:
    """ezc3d's view of the file, reduced to what a `Trial` needs (plain arrays, picklable).

    Uses the ezc3d objects the `ezc3d.c3d` wrapper itself is built on (file reader, header and
    parameter views, `ForcePlatforms`), without the wrapper's conversion of every analog channel
    and its frame-by-frame platform copy: the same numbers, in about 60 % of the time.
    """
    path = os.fspath(path)
    try:
        c3d = swig.c3d(path)
        header = ezc3d.c3d.Header(c3d.header(), swig.RotationsInfo(c3d))
        params = ezc3d.c3d.Parameters(c3d.parameters())
        points, residuals = c3d.get_points(), c3d.get_point_residuals()
        platforms, warnings = _extract_platforms(c3d)
    except AttributeError:  # another ezc3d version: its public reader
        return _read_with_wrapper(path)
    except (RuntimeError, ValueError, IndexError, TypeError, OSError) as error:
        raise _unreadable(path, error) from error
    return _raw_dict(params, header, points, residuals, platforms, warnings)


def _read_with_wrapper(path: str) -> dict[str, Any]:
    """The same dict through the public `ezc3d.c3d` reader (slower: converts every channel)."""
    warnings: list[str] = []
    try:
        c3d = ezc3d.c3d(path, extract_forceplat_data=True)
    except (RuntimeError, ValueError, IndexError) as error:
        try:
            c3d = ezc3d.c3d(path)
        except (RuntimeError, ValueError, IndexError, TypeError) as second:
            raise _unreadable(path, second) from second
        warnings.append(f"force plates skipped: ezc3d cannot extract them ({error})")
    platforms = [
        {
            **{key: np.asarray(p[key], dtype=float) for key in PLATFORM_ARRAYS},
            **{key: str(p[key]) for key in PLATFORM_UNITS},
        }
        for p in c3d["data"].get("platform", [])
    ]
    return _raw_dict(
        c3d["parameters"],
        c3d["header"],
        c3d["data"]["points"],
        c3d["data"]["meta_points"]["residuals"],
        platforms,
        warnings,
    )


def _raw_dict(
    params: Any,
    header: Any,
    points: Any,
    residuals: Any,
    platforms: list[dict[str, Any]],
    warnings: list[str],
) -> dict[str, Any]:
    """`params`, `header`: ezc3d's parameter and header views (mappings); `points`, `residuals`: arrays."""
    return {
        "params": _plain_parameters(params),
        "marker_rate_hz": float(header["points"]["frame_rate"]),
        "analog_rate_hz": float(header["analogs"]["frame_rate"]),
        "first_frame0": int(header["points"]["first_frame"]),
        "points": np.asarray(points[:3], dtype=float),
        "residuals": np.asarray(residuals[0], dtype=float),
        "n_analog_channels": int(header["analogs"]["size"]),
        "platforms": platforms,
        "warnings": warnings,
    }


def _unreadable(path: str, error: Exception) -> GaitlabError:
    return GaitlabError(
        f"{path} could not be read as a C3D file ({error}); re-export it from the capture software"
    )


def _extract_platforms(c3d: Any) -> tuple[list[dict[str, Any]], list[str]]:
    """ezc3d's force-platform extraction (types 1–4); a plate it refuses → no plates, a warning."""
    try:
        found = swig.ForcePlatforms(c3d).forcePlatforms()
    except (RuntimeError, ValueError, IndexError) as error:
        return [], [f"force plates skipped: ezc3d cannot extract them ({error})"]
    return [_plain_platform(platform) for platform in found], []


def _plain_platform(platform: Any) -> dict[str, Any]:
    """One ezc3d ForcePlatform → (3, n) arrays, as `ezc3d.c3d(..., extract_forceplat_data=True)`."""
    plain: dict[str, Any] = {}
    for key, vectors in (
        ("force", platform.forces()),
        ("moment", platform.moments()),
        ("center_of_pressure", platform.CoP()),
        ("Tz", platform.Tz()),
    ):
        stacked = np.array([vector.to_array() for vector in vectors], dtype=float)
        plain[key] = stacked.reshape(len(vectors), 3).T
    plain["corners"] = np.array([corner.to_array()[:, 0] for corner in platform.corners()]).T
    plain["origin"] = platform.origin().to_array()[:, 0]
    plain.update(
        unit_force=platform.forceUnit(),
        unit_moment=platform.momentUnit(),
        unit_position=platform.positionUnit(),
    )
    return plain


def _plain_parameters(params: Any) -> dict[str, dict[str, Any]]:
    """{GROUP: {NAME: value}} without ezc3d metadata; values as lists / arrays."""
    plain: dict[str, dict[str, Any]] = {}
    for group_name, group in params.items():
        plain[group_name.upper()] = {
            name.upper(): entry["value"]
            for name, entry in group.items()
            if name != "__METADATA__" and isinstance(entry, dict) and "value" in entry
        }
    return plain


# --------------------------------------------------------------------------- raw → Trial


def trial_from_raw(raw: dict[str, Any]) -> Trial:
    """Convert `read_c3d_raw`'s output to a `Trial` (mm, N, N·mm, s from the first frame).

    A parameter of the wrong shape or type (a damaged or hand-made file) is a GaitlabError.
    """
    try:
        return _trial_from_raw(raw)
    except (ValueError, IndexError, TypeError, KeyError) as error:
        raise GaitlabError(
            f"the C3D parameters are inconsistent ({type(error).__name__}: {error}); "
            "re-export the trial from the capture software"
        ) from error


def _trial_from_raw(raw: dict[str, Any]) -> Trial:
    params = raw["params"]
    point = params.get("POINT", {})
    scale_mm = _length_scale(_first_string(point.get("UNITS"), "mm"), "POINT:UNITS")
    labels = _concatenated_strings(point, "LABELS")
    n_points = raw["points"].shape[1]
    labels = (labels + [f"POINT{i + 1}" for i in range(len(labels), n_points)])[:n_points]
    descriptions = _concatenated_strings(point, "DESCRIPTIONS")
    descriptions = (descriptions + [""] * n_points)[:n_points]
    keep = _marker_indices(labels, point)
    markers_mm = _markers_mm(raw["points"][:, keep, :], raw["residuals"][keep, :], scale_mm)
    marker_rate_hz = raw["marker_rate_hz"]
    if not marker_rate_hz > 0:
        raise GaitlabError(
            f"the C3D header gives a marker rate of {marker_rate_hz} Hz; the file is damaged, re-export it"
        )
    plates, plate_warnings = _plates(raw, params)
    subject = _subject(params.get("PROCESSING", {}))
    plate_warnings += volt_plate_warnings(plates, params, subject.mass_kg)
    events, event_warnings = _events(params, raw["first_frame0"] / marker_rate_hz)
    has_analog = raw["n_analog_channels"] > 0 and raw["analog_rate_hz"] > 0
    return Trial(
        source_format="c3d",
        marker_rate_hz=marker_rate_hz,
        marker_labels=tuple(labels[i] for i in keep),
        marker_descriptions=tuple(descriptions[i] for i in keep),
        markers_mm=markers_mm,
        analog_rate_hz=raw["analog_rate_hz"] if has_analog else None,
        plates=plates,
        events=events,
        subject=subject,
        warnings=tuple(raw.get("warnings", [])) + plate_warnings + event_warnings,
    )


def _markers_mm(points: np.ndarray, residuals: np.ndarray, scale_mm: float) -> np.ndarray:
    """(3, n_markers, n_frames) file units → (n_frames, n_markers, 3) mm; NaN for residual < 0 or (0,0,0)."""
    xyz = np.transpose(points, (2, 1, 0)) * scale_mm
    gap = (residuals.T < 0) | np.all(xyz == 0.0, axis=2) | np.any(~np.isfinite(xyz), axis=2)
    xyz[gap] = np.nan
    return np.ascontiguousarray(xyz)


def _marker_indices(labels: list[str], point: dict[str, Any]) -> list[int]:
    """Indices of real markers: every POINT except those named in the model-output groups."""
    outputs: set[str] = set()
    for group in MODEL_OUTPUT_GROUPS:
        outputs.update(label.strip() for label in _concatenated_strings(point, group))
    return [i for i, label in enumerate(labels) if label.strip() not in outputs]


def _concatenated_strings(group: dict[str, Any], name: str) -> list[str]:
    """NAME, NAME2, NAME3… joined (C3D splits lists longer than 255 entries that way)."""
    values: list[str] = []
    suffix = ""
    index = 1
    while name + suffix in group:
        values.extend(_string_list(group[name + suffix]))
        index += 1
        suffix = str(index)
    return values


def _string_list(value: Any) -> list[str]:
    """A C3D string parameter as clean text (`io.text.clean_text`: no surrogates, no controls)."""
    if isinstance(value, str):
        return [clean_text(value)]
    return (
        [clean_text(str(v)) for v in np.ravel(np.asarray(value, dtype=object))] if value is not None else []
    )


def _first_string(value: Any, default: str) -> str:
    strings = _string_list(value) if value is not None else []
    return strings[0] if strings and strings[0] else default


def _length_scale(unit: str, where: str) -> float:
    try:
        return LENGTH_TO_MM[unit.strip().lower()]
    except KeyError:
        raise GaitlabError(
            f"{where} is '{unit}', not a length unit gaitlab knows (mm, cm, m); "
            "fix the parameter or re-export the trial in mm"
        ) from None


def _plates(
    raw: dict[str, Any], params: dict[str, dict[str, Any]]
) -> tuple[tuple[PlateRecord, ...], tuple[str, ...]]:
    moment_units = _moment_channel_units(params)
    types = np.ravel(np.asarray(params.get("FORCE_PLATFORM", {}).get("TYPE", []), dtype=float))
    plates = []
    for index, platform in enumerate(raw["platforms"], start=1):
        plate_type = int(types[index - 1]) if index <= types.size else None
        plates.append(_plate_record(index, platform, moment_units.get(index), plate_type))
    return tuple(plates), ()


def _plate_record(
    index: int, platform: dict[str, Any], moment_unit: str | None, plate_type: int | None = None
) -> PlateRecord:
    """ezc3d platform (reaction on the body, lab axes, file units) → PlateRecord (load on plate, mm).

    Type 1 plates store the COP and Tz, not moments; ezc3d's `moment` for them is not about the
    surface centre, so it is rebuilt: M = (COP − centre) × F + T (the same wrench, moved)."""
    length_mm = _length_scale(platform["unit_position"], "POINT:UNITS")
    moment_Nmm = _moment_scale(moment_unit) if moment_unit else length_mm
    corners_mm = platform["corners"].T * length_mm  # (4, 3)
    force_N, cop_mm = -platform["force"].T.copy(), platform["center_of_pressure"].T * length_mm
    free_Nmm = -platform["Tz"].T * moment_Nmm
    centre_mm = corners_mm.mean(axis=0)
    moment = -platform["moment"].T * moment_Nmm
    if plate_type == 1:  # channels are COP and Tz: the moment about the centre from them
        moment = np.cross(np.nan_to_num(cop_mm - centre_mm), force_N) + np.nan_to_num(free_Nmm)
    return PlateRecord(
        index=index,
        force_N=force_N,
        moment_Nmm=moment,
        cop_mm=cop_mm,
        free_moment_Nmm=free_Nmm,
        corners_mm=corners_mm,
        centre_mm=centre_mm,
        plate_type=plate_type,
    )


def _moment_scale(unit: str) -> float:
    compact = unit.replace(".", "").replace("·", "").replace("*", "").replace(" ", "").lower()
    scales = {"nmm": 1.0, "nm": 1000.0, "ncm": 10.0}
    if compact not in scales:
        raise GaitlabError(
            f"a force-plate moment channel has ANALOG:UNITS '{unit}'; gaitlab knows "
            "Nmm and Nm: fix the parameter or re-export the trial"
        )
    return scales[compact]


def _moment_channel_units(params: dict[str, dict[str, Any]]) -> dict[int, str]:
    """{plate index: ANALOG:UNITS of its Mx channel} for type 2/4 plates (moments stored directly)."""
    plate_group = params.get("FORCE_PLATFORM", {})
    units = _concatenated_strings(params.get("ANALOG", {}), "UNITS")
    types = np.ravel(np.asarray(plate_group.get("TYPE", []), dtype=float))
    channels = np.asarray(plate_group.get("CHANNEL", []), dtype=float)
    found: dict[int, str] = {}
    if channels.ndim != 2 or channels.shape[0] < 6:
        return found
    for plate in range(min(len(types), channels.shape[1])):
        channel = int(channels[3, plate]) - 1
        if types[plate] in (2, 4) and 0 <= channel < len(units) and units[channel]:
            found[plate + 1] = units[channel]
    return found


def _events(
    params: dict[str, dict[str, Any]], offset_s: float
) -> tuple[tuple[FileEvent, ...], tuple[str, ...]]:
    """EVENT group (Nexus style) → FileEvents, times from the first frame (C3D times are absolute)."""
    group = params.get("EVENT", {})
    times = np.asarray(group.get("TIMES", []), dtype=float)
    if times.size == 0:
        return (), ()
    times = times.reshape(2, -1) if times.ndim != 2 else times
    absolute_s = times[0] * 60.0 + times[1]
    contexts = _string_list(group.get("CONTEXTS", []))
    labels = _string_list(group.get("LABELS", []))
    events, skipped = [], []
    for i, time_s in enumerate(absolute_s):
        context = contexts[i] if i < len(contexts) else ""
        label = labels[i] if i < len(labels) else ""
        found = file_event(label, context)
        if found:
            events.append(FileEvent(side=found[0], kind=found[1], time_s=float(time_s - offset_s)))
        else:
            skipped.append(f"{context} {label}".strip() or "unnamed")
    events.sort(key=lambda event: event.time_s)
    warnings = (
        (
            f"{len(skipped)} file events skipped (not a foot contact or toe-off of one side): "
            + ", ".join(sorted(set(skipped))),
        )
        if skipped
        else ()
    )
    return tuple(events), warnings


def _subject(processing: dict[str, Any]) -> SubjectParameters:
    """PROCESSING Bodymass (kg), Height, LLegLength, RLegLength (mm) when present and positive."""

    def value(name: str) -> float | None:
        found = {key.upper(): v for key, v in processing.items()}.get(name.upper())
        numbers = np.ravel(np.asarray(found, dtype=float)) if found is not None else np.array([])
        return float(numbers[0]) if numbers.size and np.isfinite(numbers[0]) and numbers[0] > 0 else None

    return SubjectParameters(
        mass_kg=value("Bodymass"),
        height_mm=value("Height"),
        leg_length_left_mm=value("LLegLength"),
        leg_length_right_mm=value("RLegLength"),
    )
