"""The trial document's optional `clinical` block: full gait cycles per side in clinical conventions.

Shape (docs/processing.md "Clinical gait curves"; every curve is 101 points, 0–100 % in 1 % steps):

    clinical
      percent                  [0, 1, …, 100]
      channels                 {channel: "what, unit, sign"}   (CHANNELS below)
      cycles[]                 one per full cycle of either foot (ClinicalCycleDoc): times, events'
                               sources, kinetics (bool + note), curves {channel: [101]} (kinetic
                               channels only when kinetics), spatio_temporal {name: value|null},
                               trial (the source file's sha256, so pooled cycles keep their trial)
      sides.left|right         ClinicalSideDoc: n_cycles, n_kinetic_cycles,
                               curves {channel: {mean [101], sd [101]|null, n_cycles}},
                               spatio_temporal {name: {mean, sd|null, n}}
      hip_reference            "pelvis": hip flexion is the thigh relative to the pelvis
      trunk                    why there is no trunk/HAT curve (never a drawn assumption)
      mass_kg                  the mass the moments and powers are divided by (null: no kinetics)
      warnings                 what a reader of the curves must know
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict

Number = float | None  # a number, or null

CHANNELS: dict[str, str] = {
    "pelvis_tilt_deg": "pelvis tilt, deg, anterior +",
    "hip_flexion_deg": "hip flexion (thigh relative to the pelvis), deg, flexion +",
    "knee_flexion_deg": "knee flexion, deg, flexion +",
    "ankle_dorsiflexion_deg": "ankle dorsiflexion, deg, dorsiflexion + / plantarflexion −",
    "hip_extensor_moment_Nm_kg": "hip moment, internal, N·m/kg, extensor +",
    "knee_extensor_moment_Nm_kg": "knee moment, internal, N·m/kg, extensor +",
    "ankle_plantarflexor_moment_Nm_kg": "ankle moment, internal, N·m/kg, plantarflexor +",
    "hip_power_W_kg": "hip power, W/kg, generation +",
    "knee_power_W_kg": "knee power, W/kg, generation +",
    "ankle_power_W_kg": "ankle power, W/kg, generation +",
}


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class ClinicalCycleDoc(_Model):
    side: Literal["left", "right"]
    start_s: float
    end_s: float
    foot_off_s: float
    opposite_foot_off_s: float | None
    opposite_foot_contact_s: float | None
    sources: list[str]  # of the start, foot off and end events
    kinetics: bool  # a clean force-plate contact carries the stance
    kinetics_note: str = ""  # why not
    plate: int | None = None
    curves: dict[str, list[Number]]
    spatio_temporal: dict[str, Number]
    trial: str | None = None  # the trial's source sha256


class CurveDoc(_Model):
    mean: list[Number]
    sd: list[Number] | None  # sample SD (n − 1); null with one cycle
    n_cycles: int


class StatDoc(_Model):
    mean: Number
    sd: Number
    n: int


class ClinicalSideDoc(_Model):
    n_cycles: int
    n_kinetic_cycles: int
    curves: dict[str, CurveDoc]
    spatio_temporal: dict[str, StatDoc]


class ClinicalDoc(_Model):
    percent: list[float]
    channels: dict[str, str]
    cycles: list[ClinicalCycleDoc]
    sides: dict[str, ClinicalSideDoc]  # "left", "right"
    hip_reference: Literal["pelvis"] = "pelvis"
    trunk: str
    mass_kg: float | None
    warnings: list[str] = []
    n_trials: int = 1
