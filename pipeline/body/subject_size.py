"""The subject's height and mass that processing uses, and where each came from.

Order: the caller's value (the subject document: `process_trial(subject_height_mm=…,
subject_mass_kg=…)`, `gaitlab process --height-m/--mass-kg`), else the walking trial's own (C3D
PROCESSING), else its static trial's. A caller's value that differs from a file's by more than
`DISAGREE_FRACTION` is used, and a warning names the value ignored. Everything that needs height
or mass (HAT CM height, body weight for GRF % BW, the joint moments' segment parameters) reads it
from here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.io.trial import Trial

DISAGREE_FRACTION = 0.02
HEIGHT_RANGE_MM = (500.0, 2600.0)  # gaitlab.subject.v1's height_m range (the subject schemas use these)
MASS_RANGE_KG = (10.0, 400.0)  # gaitlab.subject.v1's mass_kg range
FILE_NAMES = {"trial": "the walking trial's file", "static": "the static trial's file"}


@dataclass(frozen=True)
class SubjectSize:
    height_mm: float | None = None
    height_source: str | None = None  # "subject" | "trial" | "static"; None without a height
    mass_kg: float | None = None
    mass_source: str | None = None  # "subject" | "trial" | "static"; None without a mass


def subject_size(
    trial: Trial,
    static_trial: Trial | None = None,
    *,
    subject_height_mm: float | None = None,
    subject_mass_kg: float | None = None,
) -> tuple[SubjectSize, list[str]]:
    """The height and mass to use for `trial` (a `gaitlab.pipeline.io.trial.Trial`), and warnings where the
    caller's value overrides a file's that differs (module docstring)."""
    _check("height", subject_height_mm, HEIGHT_RANGE_MM, "mm", 1000.0, "m")
    _check("mass", subject_mass_kg, MASS_RANGE_KG, "kg")
    files = [("trial", trial.subject)] + ([("static", static_trial.subject)] if static_trial else [])
    height, height_source, height_notes = _choose(
        "height", "mm", subject_height_mm, [(name, s.height_mm) for name, s in files]
    )
    mass, mass_source, mass_notes = _choose(
        "mass", "kg", subject_mass_kg, [(name, s.mass_kg) for name, s in files]
    )
    return SubjectSize(height, height_source, mass, mass_source), height_notes + mass_notes


def _choose(
    what: str, unit: str, given: float | None, files: list[tuple[str, float | None]]
) -> tuple[float | None, str | None, list[str]]:
    """(value, source, warnings): the caller's value, else the first file value present."""
    present = [(name, float(value)) for name, value in files if value]
    if given is None:
        return (present[0][1], present[0][0], []) if present else (None, None, [])
    given = float(given)
    ignored = [(name, value) for name, value in present if abs(value - given) > DISAGREE_FRACTION * given]
    notes = [
        f"subject {what} {given:.1f} {unit} (given to processing, e.g. the subject document) "
        f"used; {FILE_NAMES[name]} {value:.1f} {unit} ignored (it differs by "
        f"{100.0 * abs(value - given) / given:.1f} %): check which is right"
        for name, value in ignored
    ]
    return given, "subject", notes


def _check(
    what: str,
    value: float | str | None,
    bounds: tuple[float, float],
    unit: str,
    per_alt: float = 1.0,
    alt_unit: str | None = None,
) -> None:
    """A GaitlabError unless `value` (None: not given) is a number inside `bounds` (in `unit`);
    the message repeats it in `alt_unit` (= `per_alt` units), the unit users type."""
    if value is None:
        return
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise GaitlabError(f"subject {what} {value!r} is not a number; give it in {unit}") from None
    low, high = bounds
    if math.isfinite(number) and low < number < high:
        return

    def both(v: float) -> str:
        return f"{v:g} {unit}" + (f" ({v / per_alt:g} {alt_unit})" if alt_unit else "")

    raise GaitlabError(
        f"subject {what} {both(number)} is not plausible: expected {both(low)} to "
        f"{both(high)}; check the value and its unit"
    )
