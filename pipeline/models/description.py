"""One ladder model as data: a chain plus a sequence of phases (thesis Ch. 3–5).

    LadderModel     one built model: its `Chain`, joint names, phases and which moments are free
    ordered_chain(table, names) -> Chain

The phases are the engine's own description (`gaitlab.pipeline.dynamics.phases.Phase`: holds,
closure, the event that ends each phase; the holds are `dynamics.foot_constraint.Hold`s: Model 2's
upright HAT, §3.4.1 / Eq. 3.33; the flat foot released at heel rise, §4.4.2; the DS toe, §5.3), and
`gaitlab.pipeline.models.ladder.simulate_model` runs them with `dynamics.phases.simulate_phases`.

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
from gaitlab.pipeline.dynamics.phases import Phase
from gaitlab.pipeline.dynamics.simulation import Simulation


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
    extras: Mapping[str, float] = field(default_factory=dict)  # model-specific geometry (rad, m)
    unloaded_names: tuple[str, str] | None = None  # names of the contact-unloaded events (engine's default)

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

    def cop_from_pivot_m(self, sim: Simulation) -> np.ndarray:
        """(k,) x of the COP minus x of the ground pivot (§4.4.2): −M₀ / GRF_y while a ground hold
        holds the first segment, 0 otherwise (a point contact at the pivot); NaN for a closed chain
        (two contacts: see `grf_lead_N`, `grf_trail_N`)."""
        time = sim.time_s
        if any(p.closed for p in self.phases) or sim.phase_index is None:
            return np.full(time.shape, np.nan)
        grounded = np.array([any(h.joint == 0 for h in p.holds) for p in self.phases])[sim.phase_index]
        force = sim.grf_N[:, 1]
        held = grounded & (np.abs(force) > 1e-9)
        cop = np.zeros(time.shape)
        cop[held] = -sim.joint_moments_Nm[held, 0] / force[held]
        return cop


def ordered_chain(table: Mapping[str, Segment], names: tuple[str, ...], gravity_m_s2: float = 9.81) -> Chain:
    """The chain of `names` in that order, each segment renamed to its ladder name."""
    return Chain(
        tuple(
            Segment(n, table[n].m_kg, table[n].d_m, table[n].e_m, table[n].l_m, table[n].I_kgm2)
            for n in names
        ),
        gravity_m_s2,
    )
