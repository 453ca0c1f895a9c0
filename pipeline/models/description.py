"""One ladder model as data: a chain plus a sequence of phases (thesis Ch. 3–5).

    LadderModel     one built model: its `Chain`, joint names, phase list and which moments are free
    Phase           one sub-model run in sequence (e.g. foot flat → heel rise, §4.4.2; DS 1–3, §5.3)
    Hold            a segment held at zero angular acceleration by a joint moment computed each
                    instant (Model 2's upright HAT, §3.4.1 / Eq. 3.33; the flat foot, §4.4.2), optionally
                    released when that moment reaches zero (the COP reaches the pivot: heel rise)
    ordered_chain(table, names) -> Chain

The models themselves (inverted_pendulum, single_support, double_support) build these; the table
of models and `build(name, …)` are `gaitlab.pipeline.models.ladder`.

Conventions are `gaitlab.pipeline.dynamics.chain_model`'s: segment i's absolute angle from the vertical,
anticlockwise positive; chain order from the ground pivot; joint 0 is the ground pivot and joint j
(1…n−1) joins segment j−1 to segment j (0-based here, 1-based in the thesis and contracts.md).
`angle_offset_rad[i]` maps a chain angle to the contract's anatomical segment angle
(contracts.md "Segment angle", distal→proximal): θ_contract = θ_chain − offset. It is π for the
swing leg (whose chain runs hip → knee → ankle → MET) and π/2 for Model 5's zero-length HAT
(its CM sits on the perpendicular: thesis Table 4.3 e = 0.337 m).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from gaitlab.pipeline.dynamics.chain_model import Chain, Segment


@dataclass(frozen=True)
class Hold:
    """Segment `segment` held at zero angular acceleration by the moment of joint `joint`.

    release_event: None = held for the whole phase (Model 2's HAT, Model 3.1's static foot);
    else the holding moment is unilateral (a ground contact can only push): when the computed moment
    reaches zero the segment is released, the event is reported and the phase ends (§4.4.2).
    """

    segment: int
    joint: int
    release_event: str | None = None


@dataclass(frozen=True)
class Phase:
    """One sub-model. `segments` are indices into the model's chain that move in this phase (in
    chain order from this phase's ground pivot); `closed` pins the far end of that sub-chain to the
    ground (double support, §5.2). `end_event` names the event that ends the phase (None: it runs to
    the end of the simulation); `duration_s` is the thesis's nominal duration of the phase."""

    name: str
    segments: tuple[int, ...]
    holds: tuple[Hold, ...] = ()
    closed: bool = False
    end_event: str | None = None
    duration_s: float | None = None


@dataclass(frozen=True)
class LadderModel:
    """A built ladder model: the constant description a simulation or a fit works on."""

    name: str
    chain: Chain
    joint_names: tuple[str, ...]  # (n,) joint 0 is the ground pivot
    phases: tuple[Phase, ...]
    free_moments: tuple[bool, ...]  # (n,) joint moments set by the user / the optimiser
    angle_offset_rad: tuple[float, ...]  # (n,) θ_contract = θ_chain − offset
    initial_theta_rad: tuple[float, ...]  # (n,) a plausible initial state (thesis / Winter data)
    initial_omega_rad_s: tuple[float, ...]  # (n,)
    duration_s: float  # the thesis's simulated duration
    thesis_ref: str
    description: str
    extras: Mapping[str, object] = field(default_factory=dict)  # model-specific geometry, hooks (DS)

    @property
    def segment_names(self) -> tuple[str, ...]:
        return self.chain.names

    @property
    def n(self) -> int:
        return self.chain.n

    def contract_angles_rad(self, theta_rad: np.ndarray) -> np.ndarray:
        """(k, n) chain angles → contract segment angles, wrapped to (−π, π]."""
        angles = np.asarray(theta_rad, dtype=float) - np.asarray(self.angle_offset_rad)
        return np.pi - np.mod(np.pi - angles, 2.0 * np.pi)


def ordered_chain(table: Mapping[str, Segment], names: tuple[str, ...], gravity_m_s2: float = 9.81) -> Chain:
    """The chain of `names` in that order, each segment renamed to its ladder name."""
    return Chain(
        tuple(
            Segment(n, table[n].m_kg, table[n].d_m, table[n].e_m, table[n].l_m, table[n].I_kgm2)
            for n in names
        ),
        gravity_m_s2,
    )
