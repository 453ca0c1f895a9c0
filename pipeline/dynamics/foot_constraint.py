"""A segment held still by the moment that gives it zero angular acceleration (thesis §4.4.2).

The stance foot of Models 4 and 5 pivots about the metatarsal heads (joint 1). While it is flat, the
ground holds it: the ground moment about the pivot is the one for which θ̈_foot = 0 (solved with θ̈ as a
Lagrange multiplier, `closed_chain.constrained_dynamics_kernel`), and the centre of pressure (COP) lies
at horizontal distance (ground moment) / GRF_y from the pivot (Figure 4.4). When the COP reaches the
pivot the moment reaches zero and the foot is released (heel rise); the simulation locates that
instant by root finding ("cop_at_pivot" event). The same construction holds the trailing toe of the
double-support model flat at the far end of the closed chain until toe rise (§5.3.1–5.3.2), and
Model 2's HAT upright by the hip moment (§3.3, no release: an internal joint, not a ground contact).

`Hold.joint` numbers joints from 0: joint j is the distal joint of segment j (joint 0 = the ground
pivot, moment M_1), joint n is the far end of a closed chain (its ground moment). The hold moment μ is
reported like a joint moment M_j (it turns segment j−1 anticlockwise, segment j clockwise), so the
ground's moment ON the held segment is −μ at joint 0 and +μ at joint n.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from gaitlab.pipeline.dynamics.chain_model import Chain
from gaitlab.pipeline.errors import GaitlabError


@dataclass(frozen=True)
class Hold:
    """Segment `segment` (0-based) kept at θ̈ = 0 (and θ̇ = 0) by the moment at joint `joint`."""

    segment: int
    joint: int
    release_at_pivot: bool = True  # ground contacts: let go when the COP reaches the pivot
    contact_side: float = -1.0  # −1: the held segment rests on the ground behind the pivot (x < pivot)
    name: str = "cop_at_pivot"

    def ground_moment_Nm(self, mu_Nm: ArrayLike, n_segments: int) -> np.ndarray:
        """The ground's moment on the held segment about its pivot (anticlockwise +)."""
        if self.joint == 0:
            return -np.asarray(mu_Nm)
        if self.joint == n_segments:
            return np.asarray(mu_Nm)
        raise GaitlabError(f"hold {self.name!r} is at an internal joint, not a ground contact")


def validate_holds(chain: Chain, holds: Iterable[Hold]) -> tuple[Hold, ...]:
    holds = tuple(holds)
    for hold in holds:
        if not isinstance(hold, Hold):
            raise GaitlabError(f"holds: expected foot_constraint.Hold, got {type(hold).__name__}")
        if not 0 <= hold.segment < chain.n or hold.joint not in (hold.segment, hold.segment + 1):
            raise GaitlabError(
                f"hold {hold.name!r}: segment {hold.segment} must be a segment of the "
                f"chain (0..{chain.n - 1}) and joint one of its two ends "
                f"({hold.segment} or {hold.segment + 1}); got joint {hold.joint}"
            )
        if hold.release_at_pivot and hold.joint not in (0, chain.n):
            raise GaitlabError(
                f"hold {hold.name!r}: only a ground contact (joint 0 or {chain.n}) can be "
                "released at the pivot; set release_at_pivot=False"
            )
    if len({h.segment for h in holds}) != len(holds):
        raise GaitlabError("holds: each segment can be held only once")
    return holds


def flat_foot(chain: Chain, theta0: ArrayLike, segment: int = 0, name: str = "heel_rise") -> Hold:
    """The stance foot (segment pinned at joint 0) held flat until the COP reaches the pivot.

    The side on which the foot rests is taken from θ0: the foot runs from the pivot along u(θ),
    so it rests behind the pivot when u_x = −sin θ < 0 (heel behind the metatarsal heads).
    """
    side = float(np.sign(-np.sin(float(np.asarray(theta0, dtype=float)[segment])))) or -1.0
    return Hold(segment=segment, joint=segment, release_at_pivot=True, contact_side=side, name=name)


def flat_toe_at_far_end(chain: Chain, theta0: ArrayLike, name: str = "toe_rise") -> Hold:
    """The last segment of a closed chain (its proximal end pinned) held flat until the COP reaches
    that pin; it rests on the side −u(θ_n) of the pin."""
    k = chain.n - 1
    side = float(np.sign(np.sin(float(np.asarray(theta0, dtype=float)[k])))) or -1.0
    return Hold(segment=k, joint=chain.n, release_at_pivot=True, contact_side=side, name=name)


def upright_by_joint(segment: int, name: str = "held_upright") -> Hold:
    """Segment `segment` held at zero angular acceleration by the moment at its distal joint
    (Model 2: the HAT held upright by the hip moment, thesis §3.3 and Eq. 3.33)."""
    return Hold(segment=segment, joint=segment, release_at_pivot=False, contact_side=0.0, name=name)


def cop_offset_m(ground_moment_Nm: ArrayLike, grf_y_N: ArrayLike) -> np.ndarray:
    """Horizontal COP position relative to the pivot (m): ground moment / vertical GRF (Figure 4.4).

    NaN where the vertical force is not positive (no defined COP)."""
    moment = np.asarray(ground_moment_Nm, dtype=float)
    force = np.asarray(grf_y_N, dtype=float)
    offset = np.full(np.broadcast(moment, force).shape, np.nan)
    return np.divide(moment, force, out=offset, where=force > 0)
