"""Single-support Models 3, 3.1, 4 and 5 (thesis §4.4, Tables 4.1–4.4).

    model3    shank/foot, thigh, HAT pinned at a ground point; knee and hip moments (3 DOF, Table 4.1)
    model3.1  foot, tibia, femur, HAT; the foot held static by the ground moment, which is not
              limited (the COP may leave the foot, §4.7), + ankle moment (3 DOF, Table 4.4)
    model4    as 3.1 but the foot pivots about the metatarsal head (MET): foot flat (held by the
              ground moment: the COP lies behind the MET) → heel rise (released when the COP
              reaches the MET, §4.4.2), run in sequence (4 DOF, Table 4.2)
    model5    model4 + the swing leg; the HAT is a zero-length segment whose CM sits on the
              perpendicular, so both hips share one point (7 DOF, Table 4.3)

Chain angles follow `chain_model`; the swing leg's chain runs hip → knee → ankle → MET, so its chain
angles are the contract's + π, and Model 5's HAT chain angle is the contract's + π/2 (thesis: "the
HAT segment was modelled horizontally"). Thesis Table 4.3 gives e = +0.337 m in the thesis's sign
(CM at +e·cos θ in x, Eq. 4.2), which is e = −0.337 m in the engine's sign (e·n(θ),
n = (−cos, −sin)); a gaitlab.simulate.v1 spec gives it as printed (+0.337, the thesis's sign).
Table 4.2 prints the foot's I as 0.060 kg·m²; Tables 4.3–4.4 and Winter (1.16·(0.475·0.15)² = 0.0059)
give 0.006: 0.006 is used.

Initial states (`initial_theta_rad`): Winter's normal-cadence means (pipeline/normative/data/
Winter_normal.csv) at 12 % of the cycle (opposite toe-off, the start of single support) for the
stance leg and 62 % for the swing leg, with segment angles from the joint angles for an upright HAT
(θ_femur = hip flexion, θ_tibia = θ_femur − knee flexion, a swing foot θ = θ_tibia + θ_flat + ankle)
and rates from central differences over 10–14 % (60–64 %) of a 1.1396 s cycle; the stance foot flat.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

from gaitlab.pipeline.dynamics.chain_model import Chain, Segment
from gaitlab.pipeline.dynamics.foot_constraint import Hold, flat_foot
from gaitlab.pipeline.dynamics.phases import Phase
from gaitlab.pipeline.models.description import LadderModel, ordered_chain
from gaitlab.pipeline.models.winter_segments import (
    ankle_height_m,
    combined_segment,
    renamed,
    subject_segments,
)

SINGLE_SUPPORT_S = 0.36  # §4.5: 40 % of a 0.9 s cycle
ANKLE_HEIGHT_FRACTION = 0.039  # Winter: ankle height 0.039 H (formulas.md §3)
THESIS_HEIGHT_M = 1.80

MODEL3_SEGMENTS = ("shank_foot", "thigh", "hat")
STANCE_SEGMENTS = ("stance_foot", "stance_tibia", "stance_femur", "hat")
MODEL5_SEGMENTS = STANCE_SEGMENTS + ("swing_femur", "swing_tibia", "swing_foot")

_DEG = math.pi / 180.0
# Winter_normal.csv, derived as the module docstring says (degrees, degrees/s, contract angles)
STANCE_FEMUR_DEG, STANCE_FEMUR_DEG_S = 15.18, -59.9
STANCE_TIBIA_DEG, STANCE_TIBIA_DEG_S = -6.09, -100.0
SWING_FEMUR_DEG, SWING_FEMUR_DEG_S = -4.25, 129.4
SWING_TIBIA_DEG, SWING_TIBIA_DEG_S = -49.85, -162.5
SWING_ANKLE_DEG, SWING_ANKLE_DEG_S = -17.13, -141.9


def foot_flat_angle_rad(foot_length_m: float, ankle_height_m: float) -> float:
    """Chain angle of the MET→ankle foot segment when the foot is flat (ankle above the floor)."""
    height = min(ankle_height_m, 0.999 * foot_length_m)
    return math.atan2(math.sqrt(foot_length_m**2 - height**2), height)


def thesis_model3_segments() -> dict[str, Segment]:
    """Table 4.1."""
    return {
        "shank_foot": Segment("shank_foot", 4.880, 0.201, 0.0, 0.510, 0.220),
        "thigh": Segment("thigh", 8.000, 0.233, 0.0, 0.410, 0.140),
        "hat": Segment("hat", 67.120, 0.337, 0.0, 0.900, 13.375),
    }


def thesis_stance_segments() -> dict[str, Segment]:
    """Tables 4.2 and 4.4 (foot I 0.006, see the module docstring)."""
    return {
        "stance_foot": Segment("stance_foot", 1.160, 0.075, 0.0, 0.150, 0.006),
        "stance_tibia": Segment("stance_tibia", 3.720, 0.247, 0.0, 0.435, 0.064),
        "stance_femur": Segment("stance_femur", 8.000, 0.233, 0.0, 0.410, 0.140),
        "hat": Segment("hat", 67.120, 0.337, 0.0, 0.900, 13.375),
    }


def thesis_model5_segments() -> dict[str, Segment]:
    """Table 4.3 (HAT e in the engine's sign)."""
    table = thesis_stance_segments()
    table["hat"] = Segment("hat", 54.240, 0.0, -0.337, 0.0, 10.809)
    table["swing_femur"] = Segment("swing_femur", 8.000, 0.178, 0.0, 0.410, 0.140)
    table["swing_tibia"] = Segment("swing_tibia", 3.720, 0.188, 0.0, 0.435, 0.064)
    table["swing_foot"] = Segment("swing_foot", 1.160, 0.075, 0.0, 0.150, 0.006)
    return table


def winter_model3_segments(
    height_m: float, mass_kg: float, lengths_m: Mapping[str, float] | None = None
) -> dict[str, Segment]:
    """Shank/foot as Table A.1's foot + shank row (tibia + ankle height long), thigh, the rest on the hip."""
    parts = subject_segments(height_m, mass_kg, lengths_m)
    shank_foot = combined_segment(
        "shank_foot", "foot_and_shank", parts["tibia"].l_m + ankle_height_m(height_m), mass_kg
    )
    thigh = renamed(parts["femur"], "thigh")
    hat = renamed(parts["hat"], "hat", m_kg=mass_kg - shank_foot.m_kg - thigh.m_kg)
    return {"shank_foot": shank_foot, "thigh": thigh, "hat": hat}


def winter_stance_segments(
    height_m: float, mass_kg: float, lengths_m: Mapping[str, float] | None = None
) -> dict[str, Segment]:
    parts = subject_segments(height_m, mass_kg, lengths_m)
    table = {f"stance_{k}": renamed(parts[k], f"stance_{k}") for k in ("foot", "tibia", "femur")}
    rest = mass_kg - sum(seg.m_kg for seg in table.values())
    table["hat"] = renamed(parts["hat"], "hat", m_kg=rest)
    return table


def winter_model5_segments(
    height_m: float, mass_kg: float, lengths_m: Mapping[str, float] | None = None
) -> dict[str, Segment]:
    """Both legs and a zero-length HAT (Table A.1's HAT mass) with its CM on the perpendicular."""
    parts = subject_segments(height_m, mass_kg, lengths_m)
    table = {f"stance_{k}": renamed(parts[k], f"stance_{k}") for k in ("foot", "tibia", "femur")}
    hat = parts["hat"]
    table["hat"] = Segment("hat", hat.m_kg, 0.0, -hat.d_m, 0.0, hat.I_kgm2)
    table["swing_femur"] = renamed(parts["femur"], "swing_femur", swing=True)
    table["swing_tibia"] = renamed(parts["tibia"], "swing_tibia", swing=True)
    table["swing_foot"] = renamed(parts["foot"], "swing_foot")
    return table


def _stance_state(table: dict[str, Segment]) -> tuple[list[float], list[float], float]:
    foot = table["stance_foot"]
    height_m = foot.l_m * 12.0 if foot.l_m > 0 else THESIS_HEIGHT_M
    flat = foot_flat_angle_rad(foot.l_m, ANKLE_HEIGHT_FRACTION * height_m)
    theta = [flat, STANCE_TIBIA_DEG * _DEG, STANCE_FEMUR_DEG * _DEG, 0.0]
    omega = [0.0, STANCE_TIBIA_DEG_S * _DEG, STANCE_FEMUR_DEG_S * _DEG, 0.0]
    return theta, omega, flat


def assemble_model3(table: dict[str, Segment]) -> LadderModel:
    return LadderModel(
        name="model3",
        chain=ordered_chain(table, MODEL3_SEGMENTS),
        joint_names=("ground", "knee", "hip"),
        phases=(Phase("single_support"),),
        free_moments=(False, True, True),
        angle_offset_rad=(0.0, 0.0, 0.0),
        initial_theta_rad=(STANCE_TIBIA_DEG * _DEG, STANCE_FEMUR_DEG * _DEG, 0.0),
        initial_omega_rad_s=(STANCE_TIBIA_DEG_S * _DEG, STANCE_FEMUR_DEG_S * _DEG, 0.0),
        duration_s=SINGLE_SUPPORT_S,
        thesis_ref="§4.4.1, Table 4.1",
        description="shank/foot, thigh and HAT pivoting on a ground point (3 DOF)",
    )


def assemble_model3_1(table: dict[str, Segment]) -> LadderModel:
    theta, omega, flat = _stance_state(table)
    static_foot = Hold(segment=0, joint=0, release_at_pivot=False, contact_side=-1.0, name="static_foot")
    return LadderModel(
        name="model3.1",
        chain=ordered_chain(table, STANCE_SEGMENTS),
        joint_names=("ground", "ankle", "knee", "hip"),
        phases=(Phase("single_support", holds=(static_foot,)),),
        free_moments=(False, True, True, True),
        angle_offset_rad=(0.0,) * 4,
        initial_theta_rad=tuple(theta),
        initial_omega_rad_s=tuple(omega),
        duration_s=SINGLE_SUPPORT_S,
        thesis_ref="§4.6.1, Table 4.4",
        description="static foot (unlimited ground moment) + tibia, femur, HAT; ankle moment (3 DOF)",
        extras={"foot_flat_rad": flat},
    )


def _foot_phases(chain: Chain, theta0: list[float]) -> tuple[Phase, ...]:
    """Foot flat (held by the ground moment, the COP behind the MET) → heel rise (released when the
    COP reaches the MET, §4.4.2)."""
    flat = flat_foot(chain, theta0, 0, "heel_rise")
    return (Phase("foot_flat", holds=(flat,), end="heel_rise"), Phase("heel_rise"))


def assemble_model4(table: dict[str, Segment]) -> LadderModel:
    theta, omega, flat = _stance_state(table)
    chain = ordered_chain(table, STANCE_SEGMENTS)
    return LadderModel(
        name="model4",
        chain=chain,
        joint_names=("ground", "ankle", "knee", "hip"),
        phases=_foot_phases(chain, theta),
        free_moments=(False, True, True, True),
        angle_offset_rad=(0.0,) * 4,
        initial_theta_rad=tuple(theta),
        initial_omega_rad_s=tuple(omega),
        duration_s=SINGLE_SUPPORT_S,
        thesis_ref="§4.4.2, Table 4.2",
        description="foot pivoting on the MET: foot flat then heel rise, + tibia, femur, HAT (4 DOF)",
        extras={"foot_flat_rad": flat},
    )


def assemble_model5(table: dict[str, Segment]) -> LadderModel:
    theta, omega, flat = _stance_state(table)
    swing_foot = SWING_TIBIA_DEG + math.degrees(flat) + SWING_ANKLE_DEG
    swing_theta = [
        SWING_FEMUR_DEG * _DEG + math.pi,
        SWING_TIBIA_DEG * _DEG + math.pi,
        swing_foot * _DEG + math.pi,
    ]
    swing_omega = [
        SWING_FEMUR_DEG_S * _DEG,
        SWING_TIBIA_DEG_S * _DEG,
        (SWING_TIBIA_DEG_S + SWING_ANKLE_DEG_S) * _DEG,
    ]
    theta[3] = math.pi / 2  # upright HAT (zero-length segment, CM on the perpendicular)
    chain = ordered_chain(table, MODEL5_SEGMENTS)
    return LadderModel(
        name="model5",
        chain=chain,
        joint_names=(
            "ground",
            "stance_ankle",
            "stance_knee",
            "stance_hip",
            "swing_hip",
            "swing_knee",
            "swing_ankle",
        ),
        phases=_foot_phases(chain, theta),
        free_moments=(False,) + (True,) * 6,
        angle_offset_rad=(0.0, 0.0, 0.0, math.pi / 2, math.pi, math.pi, math.pi),
        initial_theta_rad=tuple(theta + swing_theta),
        initial_omega_rad_s=tuple(omega + swing_omega),
        duration_s=SINGLE_SUPPORT_S,
        thesis_ref="§4.4.3, Table 4.3",
        description="Model 4 + swing leg; zero-length HAT with its CM on the perpendicular (7 DOF)",
        extras={"foot_flat_rad": flat},
    )
