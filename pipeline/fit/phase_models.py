"""The chains a fit integrates, one per sub-phase of the half cycle (thesis §4.4.3, §5.3, Table 4.3).

A `PhaseModel` is a planar chain (the engine's `Chain`, chain order from the ground pivot; its links
named by contract segment) plus how its
chain angles, joints and points map onto the contract's names (contracts.md: segment angles,
joint-centre names). Chain angle θ and contract segment angle φ differ by a constant offset:
  - stance-side segments run distal→proximal in the chain: φ = θ;
  - the HAT is Model 5's zero-length segment with its CM on the normal: φ = θ + 90°;
  - swing/trailing segments run proximal→distal in the chain (hip→knee→ankle→MET): φ = θ − 180°.
Reversing a segment in the chain swaps its distal end: d → l − d, e → −e.

Phases built here (lead limb = stance limb of single support):
  - `ss_heel_rise`: Model 5, 7 segments pinned at the lead MET (thesis Table 4.3);
  - `ss_foot_flat`: the same with the lead foot held flat by the ground: 6 segments pinned at the
    lead ankle, the foot's mass resting on the floor (thesis §4.4.2's foot-flat submodel);
  - `ds_heel_rocker`: double support Phase 1, the lead foot rolling on its heel rocker (a point
    fitted to the trial: the point of the foot that moves least before foot flat), closed chain;
  - `ds`: double support with the lead foot flat and the trailing MET held on the floor: 6
    segments from the lead ankle to the trailing MET, a closed chain (thesis §5.3.2, Phase 2);
  - `ds_toe_rocker`: double support Phase 3 (§5.3.3), after the trailing MET leaves the floor: the
    chain goes on past the MET through a massless trailing toe whose tip is held on the floor
    (7 segments; the dependent segments are the trailing foot and toe, as in the thesis).
In Phases 1 and 2 the trailing toe lies flat and still on the floor, so the chain ends at the MET,
a free pivot there: a moment at that held end would leave the fit a null direction (the same moment
added at every joint of the closed loop changes no acceleration and no ground force; only the feet's
centres of pressure, which are not fitted, would tell it apart). The trailing-metatarsal moment
(§5.3, §5.8) acts in Phase 3, as the moment of the MET joint between foot and toe.
Joint moments are named by contract joint (`lead_ankle`, `lead_knee`, `lead_hip`, `trail_hip`,
`trail_knee`, `trail_ankle`, `trail_met`); `None` marks a free (unactuated) pivot.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from gaitlab.pipeline.dynamics.chain_model import Chain, Segment

HALF_PI = math.pi / 2
SWING_OFFSET = -math.pi


@dataclass(frozen=True)
class PhaseModel:
    name: str
    chain: Chain  # the links, each named by its contract segment (the engine and the fit's equations read it)
    angle_offset_rad: tuple[float, ...]  # (n,) φ = θ + offset
    point_names: tuple[str | None, ...]  # (n+1,) contract joint centre at p_1 … p_{n+1}
    joint_names: tuple[str | None, ...]  # (n,) or (n+1,) moment at joint i (None = free)
    moment_sign: tuple[float, ...]  # same length: reported = sign · chain moment
    closed: bool  # far end held on the floor (Lagrange multipliers)
    hat_index: int  # chain index whose CM is the HAT centre of mass
    fixed_segments: tuple[str, ...] = ()  # contract segments resting still on the floor
    static_mass_kg: float = 0.0  # their mass (carried straight to the floor)
    attached_points: tuple[
        tuple[str, int, float, float], ...
    ] = ()  # (name, link, along_m, normal_m): point rigid on a link

    @property
    def n(self) -> int:
        return self.chain.n

    @property
    def segment_names(self) -> tuple[str, ...]:
        """(n,) contract segment per chain link."""
        return self.chain.names

    @property
    def has_toe(self) -> bool:
        """The chain goes on through the trailing toe to its held tip (DS Phase 3, §5.3.3)."""
        return "trail_toe" in self.segment_names


def reversed_segment(s: Segment) -> Segment:
    """The same body with its chain direction reversed (proximal end first)."""
    return Segment(s.name, s.m_kg, s.l_m - s.d_m, -s.e_m, s.l_m, s.I_kgm2)


def hat_link(hat: Segment, hip_to_cm_m: float) -> Segment:
    """Model 5's HAT: zero length, CM at `hip_to_cm_m` on the normal of a link held near −90°."""
    return Segment("hat", hat.m_kg, 0.0, hip_to_cm_m, 0.0, hat.I_kgm2)


def chain_of(segments: Sequence[Segment], names: tuple[str, ...], gravity_m_s2: float) -> Chain:
    """The chain of `segments` in that order, each link named by its contract segment."""
    return Chain(
        tuple(
            Segment(name, s.m_kg, s.d_m, s.e_m, s.l_m, s.I_kgm2)
            for s, name in zip(segments, names, strict=True)
        ),
        gravity_m_s2,
    )


# a joint moment is reported as the moment on the anatomically distal segment, anticlockwise
# positive: chain joint i turns link i−1 anticlockwise, so +1 where link i−1 is the distal segment
# (stance side), −1 where link i is (swing side).
_STANCE, _SWING = 1.0, -1.0


def _ankle_up_links(seg: dict[str, Segment], hip_to_hat_cm_m: float) -> list[Segment]:
    """Lead tibia, femur, HAT, then the other leg reversed (femur, tibia, foot): the chain from the
    lead ankle that Model 5's foot flat and DS Phase 2 share. The trailing leg is `seg`'s
    `trail_femur`, `trail_tibia`, `trail_foot` where given (a subject whose legs differ), else the
    same segments as the lead leg's."""
    trail = {k: seg.get(f"trail_{k}", seg[k]) for k in ("femur", "tibia", "foot")}
    return [
        seg["tibia"],
        seg["femur"],
        hat_link(seg["hat"], hip_to_hat_cm_m),
        reversed_segment(trail["femur"]),
        reversed_segment(trail["tibia"]),
        reversed_segment(trail["foot"]),
    ]


def model5_heel_rise(seg: dict[str, Segment], hip_to_hat_cm_m: float, g: float = 9.81) -> PhaseModel:
    """Model 5 (Table 4.3): lead foot, tibia, femur, HAT, trail femur, tibia, foot; pivot lead MET."""
    links = [seg["foot"], *_ankle_up_links(seg, hip_to_hat_cm_m)]
    return PhaseModel(
        "ss_heel_rise",
        chain_of(
            links,
            ("lead_foot", "lead_tibia", "lead_femur", "hat", "trail_femur", "trail_tibia", "trail_foot"),
            g,
        ),
        (0.0, 0.0, 0.0, HALF_PI, SWING_OFFSET, SWING_OFFSET, SWING_OFFSET),
        ("lead_met", "lead_ankle", "lead_knee", "hip", None, "trail_knee", "trail_ankle", "trail_met"),
        (None, "lead_ankle", "lead_knee", "lead_hip", "trail_hip", "trail_knee", "trail_ankle"),
        (0.0, _STANCE, _STANCE, _STANCE, _SWING, _SWING, _SWING),
        closed=False,
        hat_index=3,
    )


_LEAD_ANKLE_UP_JOINTS = ("lead_ankle", "lead_knee", "lead_hip", "trail_hip", "trail_knee", "trail_ankle")
_LEAD_ANKLE_UP_SIGNS = (_STANCE, _STANCE, _STANCE, _SWING, _SWING, _SWING)
# the trailing-metatarsal moment, reported on its distal segment (the toe), like the swing side
_MET = ("trail_met",)
_MET_SIGN = (_SWING,)


def _lead_foot_flat(
    name: str, seg: dict[str, Segment], hip_to_hat_cm_m: float, g: float, *, closed: bool
) -> PhaseModel:
    """The lead foot flat on the floor, the chain pivoting at the lead ankle; `closed`: the far
    end (trailing MET) is held on the floor too (a free pivot, see the module docstring)."""
    return PhaseModel(
        name,
        chain_of(
            _ankle_up_links(seg, hip_to_hat_cm_m),
            ("lead_tibia", "lead_femur", "hat", "trail_femur", "trail_tibia", "trail_foot"),
            g,
        ),
        (0.0, 0.0, HALF_PI, SWING_OFFSET, SWING_OFFSET, SWING_OFFSET),
        ("lead_ankle", "lead_knee", "hip", None, "trail_knee", "trail_ankle", "trail_met"),
        _LEAD_ANKLE_UP_JOINTS,
        _LEAD_ANKLE_UP_SIGNS,
        closed=closed,
        hat_index=2,
        fixed_segments=("lead_foot",),
        static_mass_kg=seg["foot"].m_kg,
    )


def model5_foot_flat(seg: dict[str, Segment], hip_to_hat_cm_m: float, g: float = 9.81) -> PhaseModel:
    """Model 5's foot-flat submodel: the lead foot rests on the floor, the chain pivots at the ankle."""
    return _lead_foot_flat("ss_foot_flat", seg, hip_to_hat_cm_m, g, closed=False)


def rocker_foot(
    foot: Segment, along_m: float, normal_m: float
) -> tuple[Segment, float, tuple[str, int, float, float]]:
    """The lead foot as a link from its heel rocker to the ankle (DS Phase 1, §5.3.1).

    The rocker sits at ankle + α·a + β·n_a in the foot frame (a: ankle→MET unit, n_a: a turned
    +90°). With v = ankle − rocker = α u(φ) + β n(φ) (φ the contract foot angle), the link has
    length L = |(α, β)| and chain angle θ = φ + δ, δ = atan2(β, α). The foot's CM and the MET keep
    their places relative to the ankle (thesis: "to keep the mass in the same position").
    Returns (segment, angle offset φ − θ = −δ, attached MET point)."""
    length, delta = float(np.hypot(along_m, normal_m)), float(np.arctan2(normal_m, along_m))
    back = foot.l_m - foot.d_m  # ankle → CM distance along the foot
    seg = Segment("foot", foot.m_kg, length - back * np.cos(delta), back * np.sin(delta), length, foot.I_kgm2)
    met = ("lead_met", 0, length - foot.l_m * np.cos(delta), foot.l_m * np.sin(delta))
    return seg, -delta, met


def double_support_rocker(
    seg: dict[str, Segment],
    hip_to_hat_cm_m: float,
    rocker_along_m: float,
    rocker_normal_m: float,
    toe_length_m: float | None = None,
    g: float = 9.81,
) -> PhaseModel:
    """DS model Phase 1 (§5.3.1): the lead foot rolls on its heel rocker (pivot), the trailing MET is
    held on the floor (closed chain, 7 links). With `toe_length_m`: the trailing MET has already left
    the floor (a trial whose toe rise comes before the lead foot is flat), the chain going on through
    the toe to its held tip (8 links, `ds_heel_toe_rocker`)."""
    foot, offset, met = rocker_foot(seg["foot"], rocker_along_m, rocker_normal_m)
    toe = toe_length_m is not None
    links = [foot, *_ankle_up_links(seg, hip_to_hat_cm_m)]
    if toe_length_m is not None:
        links.append(toe_link(toe_length_m))
    return PhaseModel(
        "ds_heel_toe_rocker" if toe else "ds_heel_rocker",
        chain_of(
            links,
            ("lead_foot", "lead_tibia", "lead_femur", "hat", "trail_femur", "trail_tibia", "trail_foot")
            + (("trail_toe",) if toe else ()),
            g,
        ),
        (offset, 0.0, 0.0, HALF_PI, SWING_OFFSET, SWING_OFFSET, SWING_OFFSET)
        + ((SWING_OFFSET,) if toe else ()),
        (None, "lead_ankle", "lead_knee", "hip", None, "trail_knee", "trail_ankle", "trail_met")
        + ((None,) if toe else ()),
        (None,) + _LEAD_ANKLE_UP_JOINTS + (_MET if toe else ()),
        (0.0,) + _LEAD_ANKLE_UP_SIGNS + (_MET_SIGN if toe else ()),
        closed=True,
        hat_index=3,
        attached_points=(met,),
    )


def double_support(seg: dict[str, Segment], hip_to_hat_cm_m: float, g: float = 9.81) -> PhaseModel:
    """DS model Phase 2 (§5.3.2): lead foot flat, chain lead ankle → trailing MET held on the floor
    (the trailing toe flat and still; the MET a free pivot)."""
    return _lead_foot_flat("ds", seg, hip_to_hat_cm_m, g, closed=True)


def toe_link(length_m: float) -> Segment:
    """The trailing toe: MET → tip, massless (thesis §5.3: "this toe segment had no mass")."""
    return Segment("toe", 0.0, 0.0, 0.0, float(length_m), 0.0)


def double_support_toe_rocker(
    seg: dict[str, Segment], hip_to_hat_cm_m: float, toe_length_m: float, g: float = 9.81
) -> PhaseModel:
    """DS model Phase 3 (§5.3.3): trailing MET off the floor, the foot turning over the toe whose tip
    is held on the floor: lead ankle → … → trailing foot → toe (7 links, closed at the tip)."""
    links = [*_ankle_up_links(seg, hip_to_hat_cm_m), toe_link(toe_length_m)]
    return PhaseModel(
        "ds_toe_rocker",
        chain_of(
            links,
            ("lead_tibia", "lead_femur", "hat", "trail_femur", "trail_tibia", "trail_foot", "trail_toe"),
            g,
        ),
        (0.0, 0.0, HALF_PI, SWING_OFFSET, SWING_OFFSET, SWING_OFFSET, SWING_OFFSET),
        ("lead_ankle", "lead_knee", "hip", None, "trail_knee", "trail_ankle", "trail_met", None),
        _LEAD_ANKLE_UP_JOINTS + _MET,
        _LEAD_ANKLE_UP_SIGNS + _MET_SIGN,
        closed=True,
        hat_index=2,
        fixed_segments=("lead_foot",),
        static_mass_kg=seg["foot"].m_kg,
    )
