"""Models 1 and 2: the inverted pendulum with leg mass, and the same with an upright HAT (thesis §3.3–3.4).

Model 1 (Fig. 3.1a, Eqs 3.2–3.8): a leg of mass m1 (CM d1 from the ground pivot, inertia I1) with the
rest of the body, m2, as a point at the hip (l1 from the pivot, no inertia), collapsed into ONE
segment: m = m1 + m2, d_t = (m1·d1 + m2·l1)/m, I = I1 + m1(d_t − d1)² + m2(l1 − d_t)².

Model 2 (Fig. 3.1b, Eq. 3.33): two segments, leg and HAT, with the hip moment M computed at every
instant so that the HAT's angular acceleration is zero (it starts upright and at rest, so it stays
upright). Still one degree of freedom; the hip actuator does work on the leg (−M·θ̇1), so Model 2 is
not Model 1 with the HAT mass moved up (Table 3.3 measures the difference).

Segment parameters: Table 3.1 (1.80 m, 80 kg). Thesis Eq. 3.33's c2 prints its gravity term with the
wrong sign (−m2·d2·g·sin θ2; ∂L/∂θ2 gives +); it vanishes with the HAT upright.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

from gaitlab.pipeline.dynamics.chain_model import Chain, Segment
from gaitlab.pipeline.dynamics.foot_constraint import upright_by_joint
from gaitlab.pipeline.dynamics.phases import Phase
from gaitlab.pipeline.models.description import LadderModel
from gaitlab.pipeline.models.winter_segments import (
    ankle_height_m,
    combined_segment,
    renamed,
    subject_segments,
)

SEGMENT_NAMES = ("leg", "hat")

# Table 3.2, natural cadence: step length 0.75 m → θ0 = asin(0.75 / (2·0.95)); ω0 found by
# gaitlab.pipeline.thesis.chapter3 to give 105 steps/min (a test checks these against the root finder).
NATURAL_THETA0_RAD = math.asin(0.75 / (2 * 0.95))
NATURAL_OMEGA0_MODEL1_RAD_S = -1.80164
NATURAL_OMEGA0_MODEL2_RAD_S = -1.73807
NATURAL_STEP_S = 60.0 / 105.0


def thesis_segments() -> dict[str, Segment]:
    """Table 3.1 as printed (total leg and the rest of the body)."""
    return {
        "leg": Segment("leg", 12.88, 0.53, 0.0, 0.95, 1.25),
        "hat": Segment("hat", 67.12, 0.32, 0.0, 0.85, 18.53),
    }


def winter_segments(
    height_m: float, mass_kg: float, lengths_m: Mapping[str, float] | None = None
) -> dict[str, Segment]:
    """Table A.1: the total leg (femur + tibia + ankle height long: 0.530H by default) and the rest
    of the body, whose CM is 0.374 of the HAT length above the hip (`gaitlab.pipeline.body.anthropometry`)."""
    parts = subject_segments(height_m, mass_kg, lengths_m)
    leg_length = parts["femur"].l_m + parts["tibia"].l_m + ankle_height_m(height_m)
    leg = combined_segment("leg", "total_leg", leg_length, mass_kg)
    return {"leg": leg, "hat": renamed(parts["hat"], "hat", m_kg=mass_kg - leg.m_kg)}


def equivalent_pendulum(leg: Segment, hat: Segment) -> Segment:
    """Model 1's single segment, Eqs 3.2–3.4 (the HAT is a point mass at the hip: no I2)."""
    m_kg = leg.m_kg + hat.m_kg
    d_t = (leg.m_kg * leg.d_m + hat.m_kg * leg.l_m) / m_kg
    inertia = leg.I_kgm2 + leg.m_kg * (d_t - leg.d_m) ** 2 + hat.m_kg * (leg.l_m - d_t) ** 2
    return Segment("pendulum", m_kg, d_t, 0.0, leg.l_m, inertia)


def assemble_model1(table: dict[str, Segment]) -> LadderModel:
    chain = Chain((equivalent_pendulum(table["leg"], table["hat"]),))
    return LadderModel(
        name="model1",
        chain=chain,
        joint_names=("ground",),
        phases=(Phase("single_support"),),
        free_moments=(False,),
        angle_offset_rad=(0.0,),
        initial_theta_rad=(NATURAL_THETA0_RAD,),
        initial_omega_rad_s=(NATURAL_OMEGA0_MODEL1_RAD_S,),
        duration_s=NATURAL_STEP_S,
        thesis_ref="§3.3–3.4, Eqs 3.2–3.8, Table 3.1",
        description="inverted pendulum with leg mass; the rest of the body a point at the hip (1 DOF)",
    )


def assemble_model2(table: dict[str, Segment]) -> LadderModel:
    chain = Chain((table["leg"], table["hat"]))
    hat_upright = upright_by_joint(1, name="hat_upright")
    return LadderModel(
        name="model2",
        chain=chain,
        joint_names=("ground", "hip"),
        phases=(Phase("single_support", holds=(hat_upright,)),),
        free_moments=(False, False),
        angle_offset_rad=(0.0, 0.0),
        initial_theta_rad=(NATURAL_THETA0_RAD, 0.0),
        initial_omega_rad_s=(NATURAL_OMEGA0_MODEL2_RAD_S, 0.0),
        duration_s=NATURAL_STEP_S,
        thesis_ref="§3.3–3.4, Eq. 3.33, Table 3.1",
        description="inverted pendulum leg with a HAT held upright by the hip moment (1 DOF)",
    )
