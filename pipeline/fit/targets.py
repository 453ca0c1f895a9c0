"""Experimental targets of a fit: the chosen trial's half cycle as the mean, the subject's
trial-to-trial SD mapped onto that trial's time base (thesis §6.3.8, §6.3.7).

The thesis compares a subject's simulation with ONE chosen trial (the "mean" of Eqs 4.21–4.22 is
that trial's value at each instant), normalised by the SD of all the subject's trials, given per %
of the half cycle and stretched to the chosen trial's duration. With fewer than two usable trials
there is no SD: a stated default is used instead (`DEFAULT_SD`), and the target says so.

Joint moments are a channel group too (the trial document's lab-style inverse dynamics,
`sagittal.joint_moments_Nm`, thesis §6.3.7: the Vicon-exported moments): compared with in the
report, tracked only if `FitSettings.groups` says so (by default it does not). Where fewer than
two trials have a value at a % of the half cycle (e.g. a null moment), the default SD is used there.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from gaitlab.pipeline.documents.trial import CycleDoc, SagittalDoc, TrialDocument
from gaitlab.pipeline.errors import GaitlabError

JOINT_CENTRES = (
    "lead_met",
    "lead_ankle",
    "lead_knee",
    "hip",
    "trail_knee",
    "trail_ankle",
    "trail_met",
    "hat_cm",
)
SEGMENTS = ("lead_foot", "lead_tibia", "lead_femur", "hat", "trail_femur", "trail_tibia", "trail_foot")
MOMENTS = ("lead_ankle", "lead_knee", "lead_hip", "trail_hip", "trail_knee", "trail_ankle")
DEFAULT_SD = {"joint_centres_mm": 10.0, "segment_angles_deg": 3.0, "grf_percent_bw": 5.0, "moments_Nm": 15.0}
MIN_SD = {"joint_centres_mm": 2.0, "segment_angles_deg": 0.5, "grf_percent_bw": 1.0, "moments_Nm": 2.0}


@dataclass(frozen=True)
class Targets:
    """Per channel key ('joint_centres_mm', name, 'x'|'y') / ('segment_angles_deg', name, '') /
    ('grf_percent_bw', 'lead'|'trail', 'x'|'y') / ('moments_Nm', name, ''): mean and SD
    (n_frames,) on `time_s` (mean NaN where the trial has no value)."""

    time_s: np.ndarray  # (n_frames,) the chosen trial's window frames
    start_s: float
    toe_off_s: float
    end_s: float
    mean: dict[tuple[str, str, str], np.ndarray]
    sd: dict[tuple[str, str, str], np.ndarray]
    sd_source: str  # "trials (n = k)" or "default"
    n_trials: int


def _channels(sagittal: SagittalDoc) -> dict[tuple[str, str, str], np.ndarray]:
    out = {}
    for name in JOINT_CENTRES:
        pts = sagittal.joint_centres_mm.get(name)
        if pts is None:
            continue
        arr = np.array([[np.nan, np.nan] if p is None else p for p in pts], float)
        out[("joint_centres_mm", name, "x")] = arr[:, 0]
        out[("joint_centres_mm", name, "y")] = arr[:, 1]
    for name in SEGMENTS:
        if name in sagittal.segment_angles_deg:
            out[("segment_angles_deg", name, "")] = np.array(
                [np.nan if v is None else v for v in sagittal.segment_angles_deg[name]], float
            )
    for side in ("lead", "trail"):
        g = getattr(sagittal.grf_percent_bw, side)
        for comp in ("x", "y"):
            out[("grf_percent_bw", side, comp)] = np.array(
                [np.nan if v is None else v for v in getattr(g, comp)], float
            )
    for name in MOMENTS:
        values = (sagittal.joint_moments_Nm or {}).get(name)
        if values is not None:
            out[("moments_Nm", name, "")] = np.array([np.nan if v is None else v for v in values], float)
    return out


def _percent_curves(
    parts: tuple[CycleDoc, SagittalDoc], percent: np.ndarray
) -> dict[tuple[str, str, str], np.ndarray]:
    """Channels of one trial (its half cycle and sagittal block) resampled on % of its half cycle
    (0–100)."""
    c, sagittal = parts
    t = np.asarray(sagittal.time_s, float)
    phase = (t - c.start_s) / (c.end_s - c.start_s) * 100.0
    return {
        k: np.interp(percent, phase, v) for k, v in _channels(sagittal).items() if np.isfinite(v).sum() >= 2
    }


def _sd_per_percent(stack: np.ndarray, default: float) -> np.ndarray:
    """(101,) SD (ddof 1) over the trials (rows) with a value at each %, `default` where fewer than 2."""
    finite = np.isfinite(stack)
    count = finite.sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(finite, stack, 0.0).sum(axis=0) / count
        var = np.where(finite, (stack - mean) ** 2, 0.0).sum(axis=0) / (count - 1)
    return np.where(count >= 2, np.sqrt(var), default)


def usable_parts(doc: TrialDocument) -> tuple[CycleDoc, SagittalDoc] | None:
    """The trial's half cycle and sagittal block when it has both (and 8 frames), else None."""
    if doc.cycle is None or doc.sagittal is None or len(doc.sagittal.time_s) < 8:
        return None
    return doc.cycle, doc.sagittal


def usable(doc: TrialDocument) -> bool:
    return usable_parts(doc) is not None


def from_documents(chosen: TrialDocument, others: Sequence[TrialDocument] = ()) -> Targets:
    """Targets from the chosen trial's `TrialDocument` and the subject's other trials."""
    chosen_parts = usable_parts(chosen)
    if chosen_parts is None:
        reason = getattr(chosen, "cycle_error", None) or "no half cycle was found"
        raise GaitlabError(
            f"the fit trial has no usable half cycle ({reason}); choose a trial with "
            "a clean lead-foot contact, trailing toe-off and trailing contact"
        )
    c, sagittal = chosen_parts
    t = np.asarray(sagittal.time_s, float)
    mean = _channels(sagittal)
    docs = [chosen_parts] + [p for p in map(usable_parts, others) if p is not None]
    sd: dict[tuple[str, str, str], np.ndarray] = {}
    source = "default"
    if len(docs) >= 2:
        percent = np.linspace(0.0, 100.0, 101)
        curves = [_percent_curves(d, percent) for d in docs]
        phase = (t - c.start_s) / (c.end_s - c.start_s) * 100.0
        for key in mean:
            stack = np.array([cv[key] for cv in curves if key in cv])
            if len(stack) >= 2:
                sd[key] = np.interp(phase, percent, _sd_per_percent(stack, DEFAULT_SD[key[0]]))
                sd[key] = np.maximum(sd[key], MIN_SD[key[0]])
        source = f"trials (n = {len(docs)})"
    for key in mean:
        sd.setdefault(key, np.full(len(t), DEFAULT_SD[key[0]]))
    return Targets(t, float(c.start_s), float(c.toe_off_s), float(c.end_s), mean, sd, source, len(docs))


def window(targets: Targets, start_s: float, end_s: float) -> np.ndarray:
    """Indices (k,) of the frames in [start_s, end_s] (inclusive, half a frame of tolerance)."""
    dt = np.median(np.diff(targets.time_s))
    return np.flatnonzero((targets.time_s >= start_s - dt / 2) & (targets.time_s <= end_s + dt / 2))
