"""The double-support (DS) model, thesis §5.3: 8 segments, a massless trailing toe, 7 DOF, 3 phases.

One chain from the lead heel (model joint 0 at the origin on the floor):

    0 lead_foot (heel → ankle)   1 lead_tibia   2 lead_femur   3 hat (zero length, CM on the perpendicular)
    4 trail_femur (hip → knee)   5 trail_tibia  6 trail_foot (ankle → MET)   7 trail_toe (MET → tip, massless)

joints: 0 lead_heel, 1 lead_ankle, 2 lead_knee, 3 lead_hip, 4 trail_hip, 5 trail_knee, 6 trail_ankle,
7 trail_met (the trailing-metatarsal moment).

The far end (the toe tip) is pinned to the floor throughout (a closed chain, §5.2); the trailing
tibia and foot are the dependent pair solved from the closure (the held toe cannot be one).

    ds1  lead heel contact → lead foot flat: the lead foot rotates on its heel; the flat trailing toe
         is held by the ground moment at its tip (so the MET stays put; not released in ds1); ends
         at `lead_foot_flat` (an angle event on the lead foot).
    ds2  lead foot flat → trailing toe rise: the lead foot is held (unlimited ground moment) and
         moves no more; the toe's hold is released when the ground moment under its tip reaches
         zero, i.e. the COP reaches the toe tip: `trail_toe_rise`.
    ds3  toe rise → toe off: the toe rotates on its tip; ends at `trail_toe_off` (the trailing
         vertical force reaches zero) or at the end of the run.

The lead foot's mass stays where it is in single support relative to the ankle (thesis: "the d and e
distances for the foot were chosen so as to keep the mass in the same position"): the heel → ankle
segment carries the CM of the MET → ankle foot (its midpoint). The landing of the lead foot is a
plastic impact: its angular velocity drops to zero and the others take the mass-weighted projection
onto the new constraints (`gaitlab.pipeline.dynamics.phases`). Segment parameters: Table 4.3 (the thesis: "the same
as those for Model 5"). Foot geometry for the thesis subject: ankle height 0.039H (Winter), heel 0.05 m
behind the ankle, Winter's foot length 0.152H from heel to toe tip (so the toe is 0.091 m).

Initial state: Winter_normal.csv at 0 % of the cycle for the lead leg and 50 % for the trailing leg
(segment angles from joint angles as in `single_support`); the trailing tibia and foot are solved
from the loop closure (the trailing MET on the floor) and their rates from the velocity closure.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from gaitlab.pipeline.dynamics.chain_model import Chain, Segment
from gaitlab.pipeline.dynamics.foot_constraint import Hold, flat_toe_at_far_end
from gaitlab.pipeline.dynamics.phases import Phase
from gaitlab.pipeline.dynamics.simulation import AngleEvent
from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.models.description import LadderModel, ordered_chain
from gaitlab.pipeline.models.single_support import (
    ANKLE_HEIGHT_FRACTION,
    foot_flat_angle_rad,
    thesis_model5_segments,
    winter_model5_segments,
)

SEGMENT_NAMES = (
    "lead_foot",
    "lead_tibia",
    "lead_femur",
    "hat",
    "trail_femur",
    "trail_tibia",
    "trail_foot",
    "trail_toe",
)
JOINT_NAMES = (
    "lead_heel",
    "lead_ankle",
    "lead_knee",
    "lead_hip",
    "trail_hip",
    "trail_knee",
    "trail_ankle",
    "trail_met",
)
DOUBLE_SUPPORT_S = 0.09  # §5.4: 10 % of the cycle
HEEL_BEHIND_ANKLE_FRACTION = 0.05 / 1.80
FOOT_LENGTH_FRACTION = 0.152  # Winter: heel to toe tip

_DEG = math.pi / 180.0
# Winter_normal.csv (see the module docstring): contract angles (deg) and rates (deg/s)
LEAD_FEMUR_DEG, LEAD_FEMUR_DEG_S = 19.33, -5.7
LEAD_TIBIA_DEG, LEAD_TIBIA_DEG_S = 15.36, -147.4
LEAD_ANKLE_DEG, LEAD_ANKLE_DEG_S = 0.02, -71.5
TRAIL_FEMUR_DEG, TRAIL_FEMUR_DEG_S = -10.61, -20.4
TRAIL_TIBIA_DEG = -24.47


def thesis_segments() -> dict[str, Segment]:
    """Table 4.3 (as Model 5) with the lead foot given as the MET → ankle stance foot (`assemble`
    re-expresses it about the heel) and a massless toe."""
    return _from_model5(thesis_model5_segments(), 1.80)


def winter_segments(
    height_m: float, mass_kg: float, lengths_m: Mapping[str, float] | None = None
) -> dict[str, Segment]:
    return _from_model5(winter_model5_segments(height_m, mass_kg, lengths_m), height_m)


def _from_model5(t5: dict[str, Segment], height_m: float) -> dict[str, Segment]:
    foot = t5["stance_foot"]
    heel = HEEL_BEHIND_ANKLE_FRACTION * height_m
    toe = (
        FOOT_LENGTH_FRACTION * height_m
        - heel
        - math.sqrt(foot.l_m**2 - (ANKLE_HEIGHT_FRACTION * height_m) ** 2)
    )
    return {
        "lead_foot": Segment("lead_foot", foot.m_kg, foot.d_m, 0.0, foot.l_m, foot.I_kgm2),
        "lead_tibia": t5["stance_tibia"],
        "lead_femur": t5["stance_femur"],
        "hat": t5["hat"],
        "trail_femur": t5["swing_femur"],
        "trail_tibia": t5["swing_tibia"],
        "trail_foot": t5["swing_foot"],
        "trail_toe": Segment("trail_toe", 0.0, 0.0, 0.0, toe, 0.0),
    }


def heel_foot_segment(
    met_foot: Segment, heel_behind_m: float, ankle_height_m: float
) -> tuple[Segment, float, float]:
    """The lead foot as a heel → ankle segment carrying the MET → ankle foot's CM.

    Flat-foot frame: MET (0, 0), ankle (−a, h), heel (−a − c, 0), CM at the MET–ankle midpoint.
    Returns (segment, flat chain angle of heel→ankle, flat chain angle of MET→ankle)."""
    a = math.sqrt(met_foot.l_m**2 - ankle_height_m**2)
    axis = np.array([heel_behind_m, ankle_height_m])
    length = float(np.hypot(*axis))
    flat = math.atan2(-heel_behind_m, ankle_height_m)
    u = np.array([-math.sin(flat), math.cos(flat)])
    n = np.array([-math.cos(flat), -math.sin(flat)])
    cm = np.array([a / 2 + heel_behind_m, ankle_height_m / 2])
    segment = Segment("lead_foot", met_foot.m_kg, float(cm @ u), float(cm @ n), length, met_foot.I_kgm2)
    return segment, flat, foot_flat_angle_rad(met_foot.l_m, ankle_height_m)


def assemble(table: dict[str, Segment]) -> LadderModel:
    met_foot = table["lead_foot"]  # given as the MET → ankle foot (as in Model 5)
    height_m = met_foot.l_m * 12.0  # foot geometry scales with the foot (H/12, Table 4.3)
    foot, heel_flat, met_flat = heel_foot_segment(
        met_foot, HEEL_BEHIND_ANKLE_FRACTION * height_m, ANKLE_HEIGHT_FRACTION * height_m
    )
    table = dict(table, lead_foot=foot)
    chain = ordered_chain(table, SEGMENT_NAMES)
    offsets = (heel_flat - met_flat, 0.0, 0.0, math.pi / 2, math.pi, math.pi, math.pi, 0.0)
    theta0, omega0 = initial_state(chain, heel_flat, met_flat)
    phases = ds_phases(chain, theta0, heel_flat)
    return LadderModel(
        name="ds",
        chain=chain,
        joint_names=JOINT_NAMES,
        phases=phases,
        free_moments=(False,) + (True,) * 7,
        angle_offset_rad=offsets,
        initial_theta_rad=tuple(theta0),
        initial_omega_rad_s=tuple(omega0),
        duration_s=DOUBLE_SUPPORT_S,
        thesis_ref="§5.2–5.4",
        description="double support: closed 8-segment chain with a massless trailing toe (7 DOF), "
        "phases ds1 → ds2 → ds3",
        extras={"lead_foot_flat_rad": heel_flat, "toe_length_m": table["trail_toe"].l_m},
        unloaded_names=("left_ground", "trail_toe_off"),
    )


DEPENDENT = (5, 6)  # trail_tibia, trail_foot


def ds_phases(chain: Chain, theta0: np.ndarray, heel_flat: float) -> tuple[Phase, ...]:
    """ds1 → ds2 → ds3 (module docstring) as the engine's phases."""
    toe_flat = flat_toe_at_far_end(chain, theta0, name="trail_toe_flat")
    toe_flat = Hold(toe_flat.segment, toe_flat.joint, False, toe_flat.contact_side, toe_flat.name)
    toe = flat_toe_at_far_end(chain, theta0, name="trail_toe_rise")
    foot = Hold(0, 0, release_at_pivot=False, contact_side=-1.0, name="lead_foot_flat")
    landing = AngleEvent("lead_foot_flat", 0, heel_flat, direction=-1)
    return (
        Phase("ds1", (toe_flat,), closed=True, dependent=DEPENDENT, end=landing),
        Phase("ds2", (foot, toe), closed=True, dependent=DEPENDENT, end="trail_toe_rise"),
        Phase("ds3", (foot,), closed=True, dependent=DEPENDENT, end="trail_toe_off"),
    )


def initial_state(chain: Chain, heel_flat: float, met_flat: float) -> tuple[np.ndarray, np.ndarray]:
    """Winter's angles for the independent segments; the trailing foot solved so that the
    trailing MET is on the floor, its rate (and the trailing tibia's) from the velocity closure."""
    # MET→ankle contract angle = θ_tibia + θ_flat + ankle; the heel→ankle chain angle turns with it
    lead_foot = heel_flat + (LEAD_TIBIA_DEG + LEAD_ANKLE_DEG) * _DEG
    theta = np.array(
        [
            lead_foot,
            LEAD_TIBIA_DEG * _DEG,
            LEAD_FEMUR_DEG * _DEG,
            math.pi / 2,
            TRAIL_FEMUR_DEG * _DEG + math.pi,
            TRAIL_TIBIA_DEG * _DEG + math.pi,
            0.0,
            -math.pi / 2,
        ]
    )
    length_m = chain.arrays().l_m
    ankle_y = float(np.sum(length_m[:6] * np.cos(theta[:6])))
    if not 0.0 < ankle_y < length_m[6]:
        raise GaitlabError(
            f"the double-support chain cannot close: the trailing ankle is "
            f"{ankle_y:.3f} m above the floor with a {length_m[6]:.3f} m foot; check the "
            "segment lengths"
        )
    theta[6] = -math.acos(-ankle_y / length_m[6])  # MET ahead of and below the ankle
    omega = np.array(
        [
            (LEAD_TIBIA_DEG_S + LEAD_ANKLE_DEG_S) * _DEG,
            LEAD_TIBIA_DEG_S * _DEG,
            LEAD_FEMUR_DEG_S * _DEG,
            0.0,
            TRAIL_FEMUR_DEG_S * _DEG,
            0.0,
            0.0,
            0.0,
        ]
    )
    F = np.stack([-length_m[:7] * np.cos(theta[:7]), -length_m[:7] * np.sin(theta[:7])])
    omega[5:7] = np.linalg.solve(F[:, 5:7], -F[:, :5] @ omega[:5])
    return theta, omega
