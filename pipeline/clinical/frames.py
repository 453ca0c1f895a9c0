"""The clinical outputs frame by frame over the whole trial, for writing into a C3D.

    clinical_frames(trial, prepared, clinical) -> {label: (n_frames, 3)}, {label: kind}

Labels follow Plug-in Gait's with a `GL_` prefix (so a file that already holds Plug-in Gait's own
outputs keeps them side by side): GL_LPelvisAngles, GL_LHipAngles, GL_LKneeAngles,
GL_LAnkleAngles (deg, sagittal angle in X, Y = Z = 0: gaitlab computes sagittal angles only),
GL_LHipMoment … (N·mm/kg in X, as Plug-in Gait stores moments), GL_LHipPower … (W/kg in Z, as
Plug-in Gait), GL_LHJC, GL_LKJC, GL_LAJC (joint centres, mm, lab frame), and the same with R.
Moments and powers exist only in the frames of cycles with kinetics (`clinical.cycles[].kinetics`);
elsewhere they are gaps (NaN → written as C3D invalid points).
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from gaitlab.pipeline.body.subject_size import SubjectSize
from gaitlab.pipeline.clinical.curves import leg_inputs, trial_angles_deg, trial_cycles
from gaitlab.pipeline.clinical.kinetics import leg_cycle_kinetics
from gaitlab.pipeline.documents.clinical import ClinicalDoc
from gaitlab.pipeline.gait.analysis import GaitAnalysis
from gaitlab.pipeline.io.trial import Trial
from gaitlab.pipeline.kinematics.joint_centres import JointCentres
from gaitlab.pipeline.kinematics.markers import MarkerSet

ANGLE_LABELS = {
    "pelvis_tilt_deg": "PelvisAngles",
    "hip_flexion_deg": "HipAngles",
    "knee_flexion_deg": "KneeAngles",
    "ankle_dorsiflexion_deg": "AnkleAngles",
}
MOMENT_LABELS = {
    "hip_extensor_moment_Nm_kg": "HipMoment",
    "knee_extensor_moment_Nm_kg": "KneeMoment",
    "ankle_plantarflexor_moment_Nm_kg": "AnkleMoment",
}
POWER_LABELS = {
    "hip_power_W_kg": "HipPower",
    "knee_power_W_kg": "KneePower",
    "ankle_power_W_kg": "AnklePower",
}
CENTRE_LABELS = {"hip": "HJC", "knee": "KJC", "ankle": "AJC"}
PREFIX = "GL_"


class PreparedParts(Protocol):
    """What `clinical_frames` reads of `gaitlab.pipeline.process.PreparedTrial` (process imports the
    clinical modules, so it is named by its shape here)."""

    @property
    def markers(self) -> MarkerSet: ...
    @property
    def joints(self) -> JointCentres: ...
    @property
    def gait(self) -> GaitAnalysis: ...
    @property
    def size(self) -> SubjectSize: ...


def clinical_frames(
    trial: Trial, prepared: PreparedParts, clinical: ClinicalDoc | None, floor_mm: float
) -> tuple[dict[str, np.ndarray], dict[str, str]]:
    """({label: (n_frames, 3)}, {label: "angle"|"moment"|"power"|"marker"}) (module docstring).
    `prepared`: `gaitlab.pipeline.process.PreparedTrial`; `clinical`: its document's ClinicalDoc."""
    n = trial.n_frames
    angles = trial_angles_deg(prepared.markers, prepared.joints, prepared.gait.axes)
    out: dict[str, np.ndarray] = {}
    kinds: dict[str, str] = {}
    for side in ("left", "right"):
        s = side[0].upper()
        for channel, name in ANGLE_LABELS.items():
            out[f"{PREFIX}{s}{name}"] = _component(angles[side][channel], 0)
            kinds[f"{PREFIX}{s}{name}"] = "angle"
        for point, name in CENTRE_LABELS.items():
            out[f"{PREFIX}{s}{name}"] = np.asarray(prepared.joints.by_side[side][point], float)
            kinds[f"{PREFIX}{s}{name}"] = "marker"
        for labels, kind in ((MOMENT_LABELS, "moment"), (POWER_LABELS, "power")):
            for name in labels.values():
                out[f"{PREFIX}{s}{name}"] = np.full((n, 3), np.nan)
                kinds[f"{PREFIX}{s}{name}"] = kind
    if clinical is None or not clinical.mass_kg:
        return out, kinds
    _, cycles = trial_cycles(trial, prepared.gait)
    time_s = trial.time_s
    for cycle in (c for c in cycles if c.kinetics):
        s = cycle.side[0].upper()
        inside = np.flatnonzero((time_s >= cycle.start_s) & (time_s <= cycle.end_s))
        leg = leg_inputs(
            trial,
            cycle.side,
            prepared.joints,
            angles,
            prepared.gait,
            floor_mm,
            clinical.mass_kg,
            prepared.size.height_mm,
        )
        values = leg_cycle_kinetics(leg, cycle, 100.0 * (time_s[inside] - cycle.start_s) / cycle.duration_s)
        for channel, name in MOMENT_LABELS.items():
            out[f"{PREFIX}{s}{name}"][inside, 0] = 1000.0 * values[channel]  # N·mm/kg
            out[f"{PREFIX}{s}{name}"][inside, 1:] = 0.0
        for channel, name in POWER_LABELS.items():
            out[f"{PREFIX}{s}{name}"][inside, 2] = values[channel]
            out[f"{PREFIX}{s}{name}"][inside, :2] = 0.0
    return out, kinds


def _component(values: np.ndarray, index: int) -> np.ndarray:
    """(n,) → (n, 3) with `values` in column `index`, zeros elsewhere, NaN rows where NaN."""
    out = np.zeros((values.size, 3))
    out[:, index] = values
    out[~np.isfinite(values)] = np.nan
    return out
