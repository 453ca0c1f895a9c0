"""`gaitlab.trial.v1`: the document `gaitlab process` writes (contract: shared/docs/contracts.md).

Pydantic v2 models of exactly the contract's fields, plus a few more (marked "added"). Missing
samples (marker gaps, unknown forces) are JSON null. `TrialDocument.model_dump(mode="json")` is the
JSON; the `schema` field is stored as `schema_` in Python (pydantic reserves `schema`) and written as
`schema`.
"""

from __future__ import annotations

from typing import Final, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from gaitlab.pipeline.documents.clinical import ClinicalDoc

SCHEMA: Final = "gaitlab.trial.v1"
Side = Literal["left", "right"]
Point3 = list[float] | None  # [x, y, z] mm, or null for a gap
Point2 = list[float] | None  # [x, y] mm in the sagittal frame, or null
Number = float | None


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Source(_Model):
    path: str
    sha256: str
    format: Literal["c3d", "vicon-csv"]


class LabAxesDoc(_Model):
    vertical: str = Field(pattern=r"^[+-][xyz]$")
    progression: str = Field(pattern=r"^[+-][xyz]$")


class Pelvis(_Model):
    width_mm: float
    depth_mm: float
    hip_centre_method: Literal["harrington", "davis"]
    from_trial: Literal["static", "walking"] = "walking"  # added: where PW/PD came from


class Filter(_Model):
    kind: str
    cutoff_hz: float


class HipCentresDoc(_Model):
    left: list[Point3]
    right: list[Point3]


class ContactDoc(_Model):
    plate: int = Field(ge=1)
    side: Side | None
    start_s: float
    end_s: float | None
    clean: bool
    reason: str = ""  # added: why not clean


class EventDoc(_Model):
    side: Side
    kind: Literal["foot_contact", "toe_off"]
    time_s: float
    source: Literal["force_plate", "kinematic", "file"]
    plate: int | None = None  # added: for plate events


class CycleDoc(_Model):
    lead_side: Side
    start_s: float
    toe_off_s: float
    end_s: float
    sources: list[str] = []  # added: source of each event


class GrfSideDoc(_Model):
    x: list[Number]
    y: list[Number]


class GrfDoc(_Model):
    lead: GrfSideDoc
    trail: GrfSideDoc


class SagittalDoc(_Model):
    time_s: list[float]
    joint_centres_mm: dict[str, list[Point2]]
    segment_angles_deg: dict[str, list[Number]]
    grf_percent_bw: GrfDoc
    joint_moments_Nm: dict[str, list[Number]] | None = None  # added: lead/trail ankle, knee, hip


class NormalisedDoc(_Model):
    percent: list[float]
    joint_centres_mm: dict[str, list[Point2]]
    segment_angles_deg: dict[str, list[Number]]
    grf_percent_bw: GrfDoc
    joint_moments_Nm: dict[str, list[Number]] | None = None  # added


class BodyWeightDoc(_Model):  # added
    newton: float
    # subject: given to processing (the subject document); trial / static: that file's own mass
    # (before 2026-12-13 "subject" also meant the trial file's); else the single-support force
    source: Literal["subject", "trial", "static", "single_support_force"]
    grf_mean_vertical_percent_bw: float | None = None  # plate-vs-weight check; ~100


class TrialDocument(_Model):
    model_config = ConfigDict(
        extra="forbid", frozen=True, validate_by_name=True, validate_by_alias=True, serialize_by_alias=True
    )

    schema_: Literal["gaitlab.trial.v1"] = Field(SCHEMA, alias="schema")
    source: Source
    marker_rate_hz: float
    analog_rate_hz: float | None
    lab_axes: LabAxesDoc
    markers_used: dict[str, str]
    marker_convention: str | None = None  # added: e.g. "Plug-in Gait"
    pelvis: Pelvis
    filter: Filter | None = None
    moments_filter: Filter | None = None  # added: low-pass used for joint moments
    time_s: list[float]
    hip_centres_mm: HipCentresDoc
    contacts: list[ContactDoc]
    events: list[EventDoc]
    cycle: CycleDoc | None
    cycle_error: str | None = None
    sagittal: SagittalDoc | None
    normalised: NormalisedDoc | None
    warnings: list[str]
    body_weight: BodyWeightDoc | None = None  # added
    speed_m_s: float | None = None  # added: pelvis speed in the window
    cadence_steps_min: float | None = None  # added: 60 / half-cycle duration
    code_version: str | None = None  # added
    clinical: ClinicalDoc | None = None  # added: full cycles per side (issue 14)


CONTRACT_FIELDS = (
    "schema",
    "source",
    "marker_rate_hz",
    "analog_rate_hz",
    "lab_axes",
    "markers_used",
    "pelvis",
    "filter",
    "time_s",
    "hip_centres_mm",
    "contacts",
    "events",
    "cycle",
    "sagittal",
    "normalised",
    "warnings",
)


def points_json(points: np.ndarray) -> list[list[float] | None]:
    """(n, k) array → [[...] | None per row] (None where any coordinate is NaN)."""
    rows = np.asarray(points, dtype=float).tolist()
    finite = np.isfinite(points).all(axis=1).tolist()
    return [row if ok else None for row, ok in zip(rows, finite, strict=True)]


def numbers_json(values: np.ndarray) -> list[float | None]:
    """(n,) array → [float | None]."""
    return [None if v != v else v for v in np.asarray(values, dtype=float).tolist()]
