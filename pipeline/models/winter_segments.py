"""Segment parameters of the ladder models from a subject's height, mass and segment lengths.

The foot, tibia, femur and HAT come from the trial pipeline's anthropometry
(`gaitlab.pipeline.body.anthropometry.segment_parameters`, thesis Table A.1 and Winter's height fractions, with
measured lengths overriding them key by key). The combined segments of Models 1–3 (total leg,
foot + shank) use the same module's Winter rows, with lengths that add up the same way: leg = femur +
tibia + ankle height, shank/foot = tibia + ankle height (the defaults give Winter's 0.530H and 0.285H).

`d` is measured from the segment's distal joint in CHAIN order (from the ground). A swing segment's
chain runs hip → knee → ankle, so its d is the distance from its anatomically proximal end.
"""

from __future__ import annotations

from collections.abc import Mapping

from gaitlab.pipeline.body.anthropometry import HEIGHT_FRACTIONS, WINTER, segment_parameters
from gaitlab.pipeline.dynamics.chain_model import Segment


def subject_segments(
    height_m: float, mass_kg: float, lengths_m: Mapping[str, float] | None = None
) -> dict[str, Segment]:
    """{"foot", "tibia", "femur", "hat"} after Winter (thesis Table A.1), d from the distal joint."""
    return segment_parameters(height_m, mass_kg, dict(lengths_m) if lengths_m else None)


def combined_segment(name: str, row_name: str, length_m: float, mass_kg: float) -> Segment:
    """A Table A.1 row as one segment pinned at its distal end: m = fraction·M, I = m(Rg·l)²."""
    row = WINTER[row_name]
    m_kg = row.mass_fraction * mass_kg
    return Segment(
        name, m_kg, row.cm_from_distal * length_m, 0.0, length_m, m_kg * (row.rg_cm * length_m) ** 2
    )


def ankle_height_m(height_m: float) -> float:
    return HEIGHT_FRACTIONS["ankle_height"] * height_m


def renamed(segment: Segment, name: str, *, m_kg: float | None = None, swing: bool = False) -> Segment:
    """`segment` under the ladder's name; optionally another mass (the HAT as the rest of the
    body), or measured from its other end (a swing-leg segment)."""
    d_m = segment.l_m - segment.d_m if swing else segment.d_m
    mass = segment.m_kg if m_kg is None else m_kg
    inertia = segment.I_kgm2 * mass / segment.m_kg if segment.m_kg > 0 else segment.I_kgm2
    return Segment(name, mass, d_m, segment.e_m, segment.l_m, inertia)
