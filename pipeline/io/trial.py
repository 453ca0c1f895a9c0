"""The format-blind in-memory trial that every reader produces (C3D, Vicon Nexus CSV).

Shapes use named sizes: n_frames (marker frames), n_markers, n_analog (analog samples).
Lengths are mm, forces N, moments N·mm, times s from the start of the file's first frame.
Missing marker samples (gaps) are NaN.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

Side = Literal["left", "right"]
EventKind = Literal["foot_contact", "toe_off"]
SourceFormat = Literal["c3d", "vicon-csv"]


@dataclass(frozen=True)
class PlateRecord:
    """One force platform as stored in the file, in the lab frame, before any baseline correction.

    `force_N` is the load ON the plate (the GRF on the body is its negative).
    """

    index: int  # 1-based, as numbered in the file
    force_N: np.ndarray  # (n_analog, 3) lab frame, load on the plate
    moment_Nmm: np.ndarray  # (n_analog, 3) lab frame, about the plate's surface centre
    cop_mm: np.ndarray  # (n_analog, 3) lab frame, as the file/reader gives it
    free_moment_Nmm: np.ndarray  # (n_analog, 3) lab frame, free moment about the COP
    corners_mm: np.ndarray | None  # (4, 3) lab frame, C3D corner order; None when unknown
    centre_mm: np.ndarray | None  # (3,) lab frame, surface centre; None when unknown
    plate_type: int | None = None  # C3D FORCE_PLATFORM:TYPE (1–4); None when unknown (CSV)


@dataclass(frozen=True)
class FileEvent:
    """An event written in the file itself (e.g. Nexus 'Foot Strike'), time from the first frame."""

    side: Side
    kind: EventKind
    time_s: float


@dataclass(frozen=True)
class SubjectParameters:
    """Subject measurements the file carries (C3D PROCESSING group); None where absent."""

    mass_kg: float | None = None
    height_mm: float | None = None
    leg_length_left_mm: float | None = None
    leg_length_right_mm: float | None = None


@dataclass(frozen=True)
class Trial:
    """One recorded trial, whatever the file format it came from."""

    source_format: SourceFormat
    marker_rate_hz: float
    marker_labels: tuple[str, ...]  # (n_markers,) labels as in the file (subject prefix kept)
    marker_descriptions: tuple[str, ...]  # (n_markers,) POINT:DESCRIPTIONS, '' when none
    markers_mm: np.ndarray  # (n_frames, n_markers, 3) lab frame, NaN for gaps
    analog_rate_hz: float | None  # None when the file has no analog data
    plates: tuple[PlateRecord, ...] = ()
    events: tuple[FileEvent, ...] = ()
    subject: SubjectParameters = field(default_factory=SubjectParameters)
    warnings: tuple[str, ...] = ()  # what the reader skipped or could not read, for the user

    @property
    def n_frames(self) -> int:
        return int(self.markers_mm.shape[0])

    @property
    def time_s(self) -> np.ndarray:
        """(n_frames,) time of each marker frame, 0 at the file's first frame."""
        return np.arange(self.n_frames) / self.marker_rate_hz
