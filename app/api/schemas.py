"""Request and response bodies of the HTTP API (pydantic v2). Response models document the
contract's fields; documents produced by the pipeline (gaitlab.trial.v1, gaitlab.fit.v1) pass
through as JSON objects.

Limits (one policy, documented in OpenAPI through these constraints): every string a client sends
has a maximum length and every list or map a maximum count (below), on top of the request-body
limit (GAITLAB_MAX_JSON_KB, gaitlab.app.api.middleware) and the per-token job quotas
(gaitlab.app.jobs.kinds)."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, StringConstraints

from gaitlab.pipeline.body.subject_size import HEIGHT_RANGE_MM, MASS_RANGE_KG
from gaitlab.pipeline.documents.fit import (
    MAX_LABEL_CHARS,
    MAX_MARKERS,
    SUBJECT_ID_PATTERN,
    Label,
    SegmentLengths,
    Subject,
)

__all__ = ["MAX_LABEL_CHARS", "MAX_MARKERS"]  # the subject's limits live with its one schema

MAX_ID = 2**53
MAX_TOLERANCE_RULES = 500
MAX_PATTERN_CHARS = 200


class SubjectIn(Subject):
    """gaitlab.subject.v1 without the file paths (trials are uploaded separately): the POST /subjects
    body. Its fields and limits are the pipeline's one definition (gaitlab.pipeline.documents.fit)."""


class SubjectPatch(BaseModel):
    """The fields of a subject to correct (PATCH /subjects/{id}, the pages' edit form); those left
    out stay as they are. The limits are the one subject schema's."""

    model_config = ConfigDict(extra="forbid")
    id: str | None = Field(None, pattern=SUBJECT_ID_PATTERN, description="a new lab code (a correction)")
    height_m: float | None = Field(None, gt=HEIGHT_RANGE_MM[0] / 1000.0, lt=HEIGHT_RANGE_MM[1] / 1000.0)
    mass_kg: float | None = Field(None, gt=MASS_RANGE_KG[0], lt=MASS_RANGE_KG[1])
    segment_lengths_m: SegmentLengths | None = None
    markers: dict[Label, Label] | None = Field(None, max_length=MAX_MARKERS)


class SubjectCreated(BaseModel):
    id: str


class TrialSummary(BaseModel):
    trial_id: int
    sha256: str
    kind: str
    state: Literal["queued", "running", "processed", "failed"]
    visit_id: int | None = None


class SubjectOut(BaseModel):
    model_config = ConfigDict(extra="allow")
    schema_: str = Field(alias="schema")
    id: str
    height_m: float
    mass_kg: float
    trials: list[TrialSummary] = []
    fits: list[dict[str, Any]] = []


class SubjectList(BaseModel):
    subjects: list[SubjectOut]
    limit: int
    offset: int


class TrialAccepted(BaseModel):
    trial_id: int
    sha256: str
    state: Literal["queued", "running", "processed", "failed"]
    visit_id: int | None = None


class TrialOut(BaseModel):
    trial_id: int
    subject_id: str
    sha256: str
    kind: str
    file_name: str
    size_bytes: int
    format: str
    state: Literal["queued", "running", "processed", "failed"]
    job_id: int | None = None
    error: str | None = None
    result: dict[str, Any] | None = None
    provenance: dict[str, Any] | None = None


class TrialReprocessing(BaseModel):
    trial_id: int
    job_id: int
    state: Literal["queued"]


class FitRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")
    model: Literal["sum", "continuous"] = "sum"
    trial_id: int | None = Field(None, ge=1, le=MAX_ID)
    seed: int = Field(0, ge=0, le=2**31 - 1)


class JobAccepted(BaseModel):
    job_id: int


class JobOut(BaseModel):
    job_id: int
    kind: str
    state: Literal["queued", "running", "succeeded", "failed"]
    attempts: int
    max_attempts: int
    progress: float | None = None
    error: str | None = None
    fit_id: int | None = None
    result: dict[str, Any] | None = None
    cancel_requested: bool = False
    created_at: str
    started_at: str | None = None
    finished_at: str | None = None


class ToleranceRule(BaseModel):
    model_config = ConfigDict(extra="forbid")
    abs: float | None = Field(None, ge=0, le=1e12)
    rel: float | None = Field(None, ge=0, le=1e6)


class Tolerance(BaseModel):
    """See docs/service.md, 'Regressions'."""

    model_config = ConfigDict(extra="forbid")
    default: ToleranceRule | None = None
    metrics: dict[
        Annotated[str, StringConstraints(min_length=1, max_length=MAX_PATTERN_CHARS)], ToleranceRule
    ] = Field(default_factory=dict, max_length=MAX_TOLERANCE_RULES)


class RegressionRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")
    subject_id: str | None = Field(None, pattern=r"^[A-Za-z0-9][A-Za-z0-9._-]{0,63}$")
    model: Literal["sum", "continuous"] | None = None
    fit_ids: list[Annotated[int, Field(ge=1, le=MAX_ID)]] | None = Field(None, max_length=1000)
    tolerance: Tolerance | None = None


class RegressionAccepted(BaseModel):
    job_id: int
    regression_id: int


class RegressionOut(BaseModel):
    regression_id: int
    job_id: int | None
    state: Literal["queued", "running", "succeeded", "failed"]
    passed: bool | None
    selection: dict[str, Any]
    tolerance: dict[str, Any]
    results: list[dict[str, Any]] | None = None
    error: str | None = None


class Health(BaseModel):
    status: Literal["ok"]
    database: Literal["ok"]
    version: str
