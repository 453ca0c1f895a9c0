"""`gaitlab.subject.v1` (input of `gaitlab fit`) and `gaitlab.fit.v1` (its output), pydantic v2.

Contract fields exactly as ../shared/docs/contracts.md; extra fields are allowed (contracts may grow).
"""
from __future__ import annotations

from pathlib import Path
from typing import Any, Literal, Optional

from pydantic import BaseModel, ConfigDict, Field, field_validator

from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.body.subject_size import HEIGHT_RANGE_MM, MASS_RANGE_KG

SUBJECT_SCHEMA = "gaitlab.subject.v1"
FIT_SCHEMA = "gaitlab.fit.v1"


class SubjectDocument(BaseModel):
    model_config = ConfigDict(extra="allow", populate_by_name=True)
    schema_: Literal["gaitlab.subject.v1"] = Field(SUBJECT_SCHEMA, alias="schema")
    id: str
    height_m: float = Field(gt=HEIGHT_RANGE_MM[0] / 1000.0, lt=HEIGHT_RANGE_MM[1] / 1000.0)
    mass_kg: float = Field(gt=MASS_RANGE_KG[0], lt=MASS_RANGE_KG[1])
    segment_lengths_m: Optional[dict[str, float]] = None
    static: Optional[str] = None
    trials: list[str] = []
    fit_trial: Optional[str] = None
    markers: Optional[dict[str, str]] = None

    @field_validator("id", mode="before")
    @classmethod
    def _id_as_text(cls, v):
        return str(v) if isinstance(v, int) and not isinstance(v, bool) else v

    @classmethod
    def model_validate(cls, obj: Any, *args, **kwargs):  # GaitlabError, not a pydantic traceback
        from pydantic import ValidationError
        try:
            return super().model_validate(obj, *args, **kwargs)
        except ValidationError as error:
            first = error.errors()[0]
            where = ".".join(str(p) for p in first["loc"]) or "document"
            raise GaitlabError(f"subject document: {where}: {first['msg']} (a gaitlab.subject.v1 needs "
                               "schema, id, height_m, mass_kg and trials)") from None


def resolve_paths(subject: dict, base_dir: str | Path) -> dict:
    """Relative paths of a subject document made absolute against `base_dir` (its folder)."""
    base = Path(base_dir)
    out = dict(subject)

    def absolute(p):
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
    segment_angle_deg: Optional[float]
    joint_centre_mm: Optional[float]
    moment_Nm: Optional[float]
    grf_percent_bw: Optional[float]


class FitDocument(_Open):
    schema_: Literal["gaitlab.fit.v1"] = Field(FIT_SCHEMA, alias="schema")
    model: Literal["sum", "continuous"]
    subject_id: str
    trial_sha256: str
    code_version: str
    target: dict
    cost: dict
    timing: dict
    phases: list[Phase]
    solution: dict
    predicted: Predicted
    experimental: dict
    rms: dict
    discontinuities: dict
    summary: Summary

    @field_validator("cost")
    @classmethod
    def _cost_has_total(cls, v):
        if "total" not in v or "terms" not in v:
            raise ValueError("cost needs total and terms")
        return v
