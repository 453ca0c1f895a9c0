"""Segment parameters of the ladder models from a subject's height and mass (thesis Table A.1).

TODO: switch to `pipeline.anthropometry.segment_parameters` (the kinematics engineer's module) when
it lands; this small table is the ladder's own copy of the six Table A.1 rows so that the models can
be built today. Values checked against ../shared/reference/formulas.md §3 (Winter, Dempster data).

Lengths as fractions of height H (formulas.md §3, Winter Fig. 4.1): total leg (hip height) 0.530H,
knee height 0.285H, thigh 0.245H, shank 0.246H. Two lengths Winter does not give are taken from the
thesis's own 1.80 m subject: ankle→first metatarsal head 0.15 m = H/12 (Table 4.2) and the HAT
0.90 m = 0.5H (Tables 4.1–4.3, whose HAT CM 0.337 m = 0.374·0.90 m above the hip).

`d` is measured from the segment's distal joint in CHAIN order (from the ground), so a stance
segment's d is Winter's "from distal" fraction and a swing segment's d its "from proximal" one.
"""
from __future__ import annotations

from dataclasses import dataclass

from pipeline.dynamics.chain_model import Segment


@dataclass(frozen=True)
class WinterRow:
    """One Table A.1 row: mass fraction, CM from the proximal end / length, Rg about the CM / length."""

    mass_fraction: float
    cm_from_proximal: float
    rg_cm: float


TABLE_A1 = {
    "foot": WinterRow(0.0145, 0.5, 0.475),
    "shank": WinterRow(0.0465, 0.433, 0.302),
    "thigh": WinterRow(0.100, 0.433, 0.323),
    "foot_shank": WinterRow(0.061, 0.606, 0.416),
    "total_leg": WinterRow(0.161, 0.447, 0.326),
    "hat": WinterRow(0.678, 0.626, 0.496),
}

LENGTH_FRACTION_OF_HEIGHT = {
    "foot": 1.0 / 12.0,      # ankle → MET, thesis Table 4.2 (0.15 m of 1.80 m)
    "shank": 0.246,
    "thigh": 0.245,
    "foot_shank": 0.285,     # knee height above the floor
    "total_leg": 0.530,      # hip (greater trochanter) height
    "hat": 0.5,              # thesis Tables 4.1–4.3 (0.90 m of 1.80 m)
}


def winter_segment(name: str, row_name: str, height_m: float, mass_kg: float, *,
                   from_distal: bool = True, mass_kg_override: float | None = None,
                   length_m: float | None = None) -> Segment:
    """A Table A.1 segment: m = fraction·M (or `mass_kg_override`), l = fraction·H (or `length_m`),
    d from the chain-distal joint, I = m·(Rg·l)² about the CM."""
    row = TABLE_A1[row_name]
    l_m = LENGTH_FRACTION_OF_HEIGHT[row_name] * height_m if length_m is None else length_m
    m_kg = row.mass_fraction * mass_kg if mass_kg_override is None else mass_kg_override
    fraction = (1.0 - row.cm_from_proximal) if from_distal else row.cm_from_proximal
    return Segment(name, m_kg, fraction * l_m, 0.0, l_m, m_kg * (row.rg_cm * l_m) ** 2)
