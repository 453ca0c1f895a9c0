"""`gaitlab.subject.v1` (input of `gaitlab fit`) and `gaitlab.fit.v1` (its output), pydantic v2.

Contract fields exactly as ../shared/docs/contracts.md; extra fields are allowed (contracts may grow).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, Final, Literal

from pydantic import BaseModel, ConfigDict, Field, StringConstraints, ValidationError, field_validator

from gaitlab.pipeline.body.subject_size import HEIGHT_RANGE_MM, MASS_RANGE_KG
from gaitlab.pipeline.errors import GaitlabError

SUBJECT_SCHEMA: Final = "gaitlab.subject.v1"
FIT_SCHEMA: Final = "gaitlab.fit.v1"


SUBJECT_ID_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9._-]{0,63}$"
MAX_MARKERS = 200  # entries of a subject's marker map
MAX_LABEL_CHARS = 64  # a marker name or a label in a file
Label = Annotated[str, StringConstraints(min_length=1, max_length=MAX_LABEL_CHARS)]


class SegmentLengths(BaseModel):
    """Sagittal segment lengths (m) that override those measured in the trial."""

    model_config = ConfigDict(extra="forbid")
    femur: float | None = Field(None, gt=0, lt=1.5)
    tibia: float | None = Field(None, gt=0, lt=1.5)
    foot: float | None = Field(None, gt=0, lt=1.0)
    toe: float | None = Field(None, gt=0, lt=1.0)


class Subject(BaseModel):
    """`gaitlab.subject.v1` without file paths: the person (the HTTP API's POST /subjects body;
    the service stores the trials itself). The one definition of a subject's fields."""

    model_config = ConfigDict(extra="forbid", populate_by_name=True)
    schema_: Literal["gaitlab.subject.v1"] = Field(SUBJECT_SCHEMA, alias="schema")
    id: str = Field(pattern=SUBJECT_ID_PATTERN, description="the lab's code for the subject (never a name)")
    height_m: float = Field(
        gt=HEIGHT_RANGE_MM[0] / 1000.0, lt=HEIGHT_RANGE_MM[1] / 1000.0
    )  # what processing takes
    mass_kg: float = Field(gt=MASS_RANGE_KG[0], lt=MASS_RANGE_KG[1])
    segment_lengths_m: SegmentLengths | None = None
    markers: dict[Label, Label] | None = Field(
        None,
        max_length=MAX_MARKERS,
        description=f"canonical marker name → label in the files (at most {MAX_MARKERS} entries "
        f"of at most {MAX_LABEL_CHARS} characters each)",
    )

    @field_validator("id", mode="before")
    @classmethod
    def _id_as_text(cls, v: Any) -> Any:
        return str(v) if isinstance(v, int) and not isinstance(v, bool) else v

    def lengths_m(self) -> dict[str, float]:
        """The given segment lengths (m), only those set."""
        return {} if self.segment_lengths_m is None else self.segment_lengths_m.model_dump(exclude_none=True)


class SubjectDocument(Subject):
    """`gaitlab.subject.v1` as a file (`gaitlab fit`, `gaitlab study`): the subject and its trials'
    paths (relative to the file; `resolve_paths`)."""

    static: str | None = None
    trials: list[str] = []
    fit_trial: str | None = None


def subject_document(obj: Any) -> SubjectDocument:
    """A validated SubjectDocument, or a GaitlabError saying what is wrong (not a pydantic traceback)."""
    if isinstance(obj, SubjectDocument):
        return obj
    try:
        return SubjectDocument.model_validate(obj)
    except ValidationError as error:
        first = error.errors()[0]
        where = ".".join(str(p) for p in first["loc"]) or "document"
        raise GaitlabError(
            f"subject document: {where}: {first['msg']} (a gaitlab.subject.v1 needs "
            "schema, id, height_m, mass_kg and trials)"
        ) from None


def resolve_paths(subject: dict[str, Any], base_dir: str | Path) -> dict[str, Any]:
    """Relative paths of a subject document made absolute against `base_dir` (its folder)."""
    base = Path(base_dir)
    out = dict(subject)

    def absolute(p: str | None) -> str | None:
        return None if p is None else str((base / p).resolve()) if not Path(p).is_absolute() else str(p)

    for key in ("static", "fit_trial"):
        if out.get(key):
            out[key] = absolute(out[key])
    out["trials"] = [absolute(p) for p in out.get("trials", [])]
    return out


class _Open(BaseModel):
    model_config = ConfigDict(extra="allow", populate_by_name=True)


class Phase(_Open):
    name: str
    start_s: float
    end_s: float


class Predicted(_Open):
    time_s: list[float]
    joint_centres_mm: dict[str, list[list[float]]]
    segment_angles_deg: dict[str, list[float]]
    moments_Nm: dict[str, list[float]]
    grf_percent_bw: dict[str, dict[str, list[float]]]


class Summary(_Open):
    segment_angle_deg: float | None
    joint_centre_mm: float | None
    moment_Nm: float | None
    grf_percent_bw: float | None


class FitDocument(_Open):
    schema_: Literal["gaitlab.fit.v1"] = Field(FIT_SCHEMA, alias="schema")
    model: Literal["sum", "continuous"]
    subject_id: str
    trial_sha256: str
    code_version: str
    target: dict[str, Any]
    cost: dict[str, Any]
    timing: dict[str, Any]
    phases: list[Phase]
    solution: dict[str, Any]
    predicted: Predicted
    experimental: dict[str, Any]
    rms: dict[str, Any]
    discontinuities: dict[str, Any]
    summary: Summary
    # which priors held the moment nodes; `id_ridge_applied` names the stages pulled toward the
    # trial's own inverse dynamics (then the moments are weakly tracked, not only predicted)
    moment_prior: dict[str, Any] | None = None

    @field_validator("cost")
    @classmethod
    def _cost_has_total(cls, v: dict[str, Any]) -> dict[str, Any]:
        if "total" not in v or "terms" not in v:
            raise ValueError("cost needs total and terms")
        return v
