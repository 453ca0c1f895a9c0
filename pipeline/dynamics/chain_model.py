"""The constant description of a planar chain (the "model" of model/data): segment parameters.

Conventions (thesis §4.3.2, contracts.md `gaitlab simulate`):
- Segment i has an absolute angle theta_i from the vertical (+y), anticlockwise positive when viewed
  with progression to the right. Its distal→proximal unit axis is u(theta) = (-sin theta, cos theta);
  its normal, u turned 90° anticlockwise, is n(theta) = (-cos theta, -sin theta).
- Chain order runs from the ground: segment 1 is pinned at its distal end (joint 1) to the ground;
  joint i (2…n) joins the proximal end of segment i-1 to the distal end of segment i.
- The centre of mass of segment i is at p_i + d_i·u(theta_i) + e_i·n(theta_i), p_i its distal joint.
  A zero-length segment (l = 0) with e ≠ 0 places a mass beside a joint (Model 5's HAT between legs).
- Joint moments: the generalised force on segment i is Q_i = M_{i+1} − M_i (M_{n+1} = 0), thesis
  Eq. 3.13: M_i turns segment i−1 anticlockwise and segment i clockwise.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gaitlab.pipeline.errors import GaitlabError


@dataclass(frozen=True)
class Segment:
    name: str
    m_kg: float  # mass
    d_m: float  # CM distance along the distal→proximal axis from the distal joint
    e_m: float  # CM offset along the anticlockwise normal n(theta)
    l_m: float  # distal joint to proximal joint
    I_kgm2: float  # moment of inertia about the CM

    def __post_init__(self) -> None:
        for name in ("m_kg", "d_m", "e_m", "l_m", "I_kgm2"):
            value = getattr(self, name)
            if not np.isfinite(value):
                raise GaitlabError(f"segment {self.name!r}: {name} is {value}; give a finite number")
        if self.m_kg < 0 or self.I_kgm2 < 0 or self.l_m < 0:
            raise GaitlabError(
                f"segment {self.name!r}: mass, length and inertia must be >= 0 "
                f"(got m_kg={self.m_kg}, l_m={self.l_m}, I_kgm2={self.I_kgm2})"
            )


@dataclass(frozen=True)
class ChainArrays:
    """The same parameters as contiguous float64 arrays (n_segments,) for compiled code."""

    m_kg: np.ndarray
    d_m: np.ndarray
    e_m: np.ndarray
    l_m: np.ndarray
    I_kgm2: np.ndarray


@dataclass(frozen=True)
class Chain:
    segments: tuple[Segment, ...]
    gravity_m_s2: float = 9.81

    @property
    def n(self) -> int:
        return len(self.segments)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(s.name for s in self.segments)

    # the parameters as tuples (n,): what the fit's equations (`dynamics.symbolic_chain`) read from a chain
    @property
    def m_kg(self) -> tuple[float, ...]:
        return tuple(s.m_kg for s in self.segments)

    @property
    def d_m(self) -> tuple[float, ...]:
        return tuple(s.d_m for s in self.segments)

    @property
    def e_m(self) -> tuple[float, ...]:
        return tuple(s.e_m for s in self.segments)

    @property
    def l_m(self) -> tuple[float, ...]:
        return tuple(s.l_m for s in self.segments)

    @property
    def I_kgm2(self) -> tuple[float, ...]:
        return tuple(s.I_kgm2 for s in self.segments)

    def arrays(self) -> ChainArrays:
        def column(attr: str) -> np.ndarray:
            return np.ascontiguousarray([getattr(s, attr) for s in self.segments], dtype=np.float64)

        return ChainArrays(column("m_kg"), column("d_m"), column("e_m"), column("l_m"), column("I_kgm2"))

    def index(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError:
            raise GaitlabError(f"no segment named {name!r}; the chain has {', '.join(self.names)}") from None
