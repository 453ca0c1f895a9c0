"""Joint moments of the analysed half cycle for the trial document (`sagittal.joint_moments_Nm`).

Per leg (lead, trail): the sagittal MET, ankle, knee and the (mean) hip centre of the whole trial,
low-passed (4th-order zero-lag Butterworth, `CUTOFF_HZ`), differentiated twice, and
`gaitlab.pipeline.kinetics.leg_inverse_dynamics.leg_moments_Nm` bottom-up from the foot's GRF at its COP. Segment
masses, CM fractions and radii of gyration: Winter (`anthropometry.segment_parameters`, thesis
Table A.1) from the subject's height and mass, with the segment LENGTHS measured (median over the
trial of MET–ankle, ankle–knee, knee–hip in the sagittal plane) so that I = m (ρ l)² and the CM
fraction apply to the markers' own segments. A foot in swing has zero GRF; a foot in stance whose
GRF is unknown (off the plates, or sharing a plate with the other foot) gives null moments.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from gaitlab.pipeline.body.anthropometry import segment_parameters
from gaitlab.pipeline.body.subject_size import SubjectSize
from gaitlab.pipeline.dynamics.chain_model import Segment
from gaitlab.pipeline.gait.axes import LabAxes
from gaitlab.pipeline.gait.contacts import Contact
from gaitlab.pipeline.gait.force_plates import PlateForces
from gaitlab.pipeline.gait.half_cycle import HalfCycle
from gaitlab.pipeline.io.trial import Trial
from gaitlab.pipeline.kinematics.normalise import normalise_half_cycle
from gaitlab.pipeline.kinematics.sagittal import to_sagittal_mm
from gaitlab.pipeline.kinetics.foot_grf import G_M_S2, BodyWeight, contact_samples
from gaitlab.pipeline.kinetics.leg_inverse_dynamics import (
    JOINTS,
    POINTS,
    SEGMENTS,
    LegKinematics,
    leg_kinematics,
    leg_moments_Nm,
    lowpass,
    measured_lengths_m,
)

CUTOFF_HZ = 6.0
LIGHT_LOAD_N = 20.0  # below this a foot without a plate COP gets it under mid-foot (error < ~2 N·m)
FILTER_KIND = "butterworth_zero_lag_order4"  # 4th-order design, filtfilt


@dataclass(frozen=True)
class MomentInputs:
    time_s: np.ndarray  # (n_frames,) whole trial
    rate_hz: float
    points_mm: dict[str, np.ndarray]  # contract sagittal joint centres {name: (n_frames, 2)}
    height_m: float
    mass_kg: float
    cutoff_hz: float | None = CUTOFF_HZ


def foot_cop_mm(
    side: str, time_s: np.ndarray, contacts: Iterable[Contact], plates: Iterable[PlateForces]
) -> np.ndarray:
    """(n_times, 3) lab COP of foot `side`: the vertical-force-weighted mean of the COPs of the
    plates it is on (NaN where none, or where every plate's COP is undefined: load < 10 N).
    A contact that is unclean only because the trial starts or ends with it still measures this
    foot; a shared plate (another foot on it) makes `foot_grf_N` NaN from `shared_from_s` on."""
    weighted, load = np.zeros((time_s.size, 3)), np.zeros(time_s.size)
    for _, plate, inside, rows in contact_samples(side, time_s, contacts, plates):
        cop = plate.cop_mm[rows]
        known = np.isfinite(cop).all(axis=1)  # NaN below COP_MIN_FORCE_N (10 N): no weight
        vertical = np.where(known, np.clip(plate.vertical_N[rows], 0.0, None), 0.0)
        weighted[inside] += vertical[:, None] * np.nan_to_num(cop)
        load[inside] += vertical
    with np.errstate(invalid="ignore", divide="ignore"):
        cop = weighted / load[:, None]
    cop[load <= 0] = np.nan
    return cop


def leg_points_m(points_mm: dict[str, np.ndarray], role: str) -> np.ndarray:
    """(n_frames, 4, 2) MET, ankle, knee, hip of leg `role` (lead|trail) in metres."""
    names = [f"{role}_{p}" if p != "hip" else "hip" for p in POINTS]
    return np.stack([np.asarray(points_mm[n], float) for n in names], axis=1) / 1000.0


def leg_segments(height_m: float, mass_kg: float, lengths_m: dict[str, float]) -> tuple[Segment, ...]:
    chain = segment_parameters(height_m, mass_kg, {k: v for k, v in lengths_m.items() if np.isfinite(v)})
    return tuple(chain[name] for name in SEGMENTS)


def window_moments_Nm(
    inputs: MomentInputs,
    grf_N: dict[str, np.ndarray],
    cop_mm: dict[str, np.ndarray],
    resample: Callable[[np.ndarray], np.ndarray],
    roles: tuple[str, ...] = ("lead", "trail"),
) -> dict[str, np.ndarray]:
    """{lead_ankle … trail_hip: (n_times,) N·m} at some times from the sagittal GRF {role: (n, 2)} N
    and COP {role: (n, 2)} mm at those times; `resample(values (n_frames, ...)) -> (n_times, ...)`
    carries the whole-trial kinematics to them (frame selection, or the normalisation); `roles`:
    the legs to compute (the clinical curves compute one side at a time)."""
    out = {}
    for role in roles:
        raw = leg_points_m(inputs.points_mm, role)
        segments = leg_segments(inputs.height_m, inputs.mass_kg, measured_lengths_m(raw))
        kin = leg_kinematics(lowpass(raw, inputs.rate_hz, inputs.cutoff_hz), inputs.rate_hz, segments)
        at = LegKinematics(resample(kin.points_m), resample(kin.cm_acc_m_s2), resample(kin.alpha_rad_s2))
        cop = np.asarray(cop_mm[role], float) / 1000.0
        force = np.asarray(grf_N[role], float)
        swing = np.all(force == 0.0, axis=1)
        cop = np.where(swing[:, None], at.points_m[:, 0], cop)  # zero force: any point will do
        light = ~np.isfinite(cop).all(axis=1) & (np.linalg.norm(force, axis=1) < LIGHT_LOAD_N)
        cop = np.where(light[:, None], _under_mid_foot(at.points_m), cop)
        moments = leg_moments_Nm(at, segments, force, cop)
        for j, joint in enumerate(JOINTS):
            out[f"{role}_{joint}"] = moments[:, j]
    return out


def _under_mid_foot(points_m: np.ndarray) -> np.ndarray:
    """(k, 2) the floor point (y = 0) below the middle of MET–ankle."""
    mid = (points_m[:, 0] + points_m[:, 1]) / 2.0
    return np.stack([mid[:, 0], np.zeros(len(mid))], axis=1)


def subject_mass_kg(mass_kg: float | None, body_weight_N: float | None) -> float | None:
    """The subject's mass, else body weight / g."""
    if mass_kg:
        return float(mass_kg)
    return None if not body_weight_N else float(body_weight_N) / G_M_S2


@dataclass(frozen=True)
class DocumentMoments:
    sagittal: dict[str, Any] | None  # {lead_ankle …: (n_window_frames,)} N·m, or None
    normalised: dict[str, Any] | None  # {…: (51,)} N·m, or None
    cutoff_hz: float | None


class MomentWindow(Protocol):
    """What `document_moments` reads of its window: `gaitlab.pipeline.window.WindowInputs` (which
    imports this module, so it is named by its shape here)."""

    @property
    def trial(self) -> Trial: ...
    @property
    def cycle(self) -> HalfCycle: ...
    @property
    def size(self) -> SubjectSize: ...
    @property
    def contacts(self) -> list[Contact]: ...
    @property
    def plates(self) -> tuple[PlateForces, ...]: ...
    @property
    def axes(self) -> LabAxes: ...


def document_moments(
    inputs: MomentWindow,
    points_mm: dict[str, np.ndarray],
    frames: np.ndarray,
    targets_s: np.ndarray,
    grf_percent: dict[str, np.ndarray],
    grf_percent_targets: dict[str, np.ndarray],
    weight: BodyWeight | None,
    origin_x_mm: float,
    floor_mm: float,
    warnings: list[str],
) -> DocumentMoments:
    """The window's moments at its frames and at the 51 normalised times (`window_document` inputs:
    a `WindowInputs`, its whole-trial sagittal points, and its GRF in % BW with the BodyWeight).
    The low-pass is this module's `CUTOFF_HZ` at call time (None: raw positions, for checks)."""
    trial, cycle = inputs.trial, inputs.cycle
    height_mm = inputs.size.height_mm
    mass = subject_mass_kg(inputs.size.mass_kg, None if weight is None else weight.newton)
    if not height_mm or not mass:
        warnings.append("no subject height or body mass: joint moments are null")
        return DocumentMoments(None, None, None)
    if weight is None:  # `body_weight` gives one whenever a mass is known
        raise ValueError("joint moments need the body weight the GRF (% BW) was scaled by")
    cutoff_hz = CUTOFF_HZ
    moment_inputs = MomentInputs(
        trial.time_s, trial.marker_rate_hz, points_mm, float(height_mm) / 1000.0, mass, cutoff_hz
    )
    sides = {"lead": cycle.lead_side, "trail": cycle.trail_side}

    def at(
        times_s: np.ndarray, percent: dict[str, np.ndarray], resample: Callable[[np.ndarray], np.ndarray]
    ) -> dict[str, np.ndarray]:
        force = {r: np.asarray(percent[r], float) * weight.newton / 100.0 for r in sides}
        cop = {
            r: to_sagittal_mm(
                foot_cop_mm(s, times_s, inputs.contacts, inputs.plates), inputs.axes, origin_x_mm, floor_mm
            )
            for r, s in sides.items()
        }
        return window_moments_Nm(moment_inputs, force, cop, resample)

    sagittal = at(trial.time_s[frames], grf_percent, lambda v: v[frames])
    normalised = at(
        targets_s,
        grf_percent_targets,
        lambda v: normalise_half_cycle(trial.time_s, v, cycle.start_s, cycle.end_s, targets_s.size),
    )
    if any(np.isnan(v).any() for v in sagittal.values()):
        warnings.append(
            "part of the window's joint moments is unknown (a stance foot's GRF or COP "
            "is unknown, or a joint centre is missing): null there"
        )
    return DocumentMoments(sagittal, normalised, cutoff_hz)
