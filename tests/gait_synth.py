"""A small synthetic walker on force plates, in any lab orientation (for the plate/contact/event tests).

Gait (s): right foot contact at 0.10, left at 0.60, right at 1.10, left at 1.60; stance 0.62 s, so
each toe-off is 0.62 s after its contact and double support lasts 0.12 s. Each footprint lands on its
own plate (500 × 400 mm), 600 mm apart along progression; the vertical GRF of a stance is a half sine
of PEAK_N, the COP moves from heel to toe. Marker positions are built in a "canonical" frame
(x progression, y left, z up) and mapped into the lab by `orientation`.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from gaitlab.pipeline.io.trial import FileEvent, PlateRecord, SubjectParameters, Trial

MARKER_HZ = 100.0
ANALOG_HZ = 1000.0
DURATION_S = 2.0
STANCE_S = 0.62
PEAK_N = 800.0
STEP_MM = 600.0
FOOT_LENGTH_MM = 200.0
CONTACTS = (("right", 0.10), ("left", 0.60), ("right", 1.10), ("left", 1.60))
HALF_WIDTH_MM = {"left": 90.0, "right": -90.0}

# canonical (x progression, y left, z up) → lab: a 3×3 matrix with lab = M @ canonical
ORIENTATIONS = {
    "z-up +x": np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1]], float),
    "z-up -y": np.array([[0, 1, 0], [-1, 0, 0], [0, 0, 1]], float),
    "y-up -x": np.array([[-1, 0, 0], [0, 0, 1], [0, 1, 0]], float),
    "y-up +z": np.array([[0, 1, 0], [0, 0, 1], [1, 0, 0]], float),
}
EXPECTED_AXES = {
    "z-up +x": ("+z", "+x"),
    "z-up -y": ("+z", "-y"),
    "y-up -x": ("+y", "-x"),
    "y-up +z": ("+y", "+z"),
}


@dataclass(frozen=True)
class SyntheticWalk:
    trial: Trial
    contacts: tuple[tuple[str, float, float, int], ...]  # (side, start_s, end_s, plate index)


def footprint_x_mm(k: int) -> float:
    return 300.0 + STEP_MM * k


def _foot_heel_track(side: str, time_s: np.ndarray) -> np.ndarray:
    """(n, 3) canonical heel positions: still in stance, a smooth swing between footprints."""
    prints = [(k, t0) for k, (s, t0) in enumerate(CONTACTS) if s == side]
    earlier = {"left": (-1, 0.10 - 0.5), "right": (-2, 0.10 - 1.0)}[side]
    prints = [earlier] + prints + [(len(CONTACTS) + (0 if side == "right" else 1), prints[-1][1] + 1.0)]
    xs = np.full(time_s.size, np.nan)
    zs = np.full(time_s.size, 50.0)
    for (k0, t0), (k1, t1) in itertools.pairwise(prints):
        lift = t0 + STANCE_S
        stance = (time_s >= t0) & (time_s < lift)
        xs[stance] = footprint_x_mm(k0)
        swing = (time_s >= lift) & (time_s < t1)
        u = (time_s[swing] - lift) / (t1 - lift)
        xs[swing] = (
            footprint_x_mm(k0) + (footprint_x_mm(k1) - footprint_x_mm(k0)) * (1 - np.cos(np.pi * u)) / 2
        )
        zs[swing] = 50.0 + 120.0 * np.sin(np.pi * u)
    return np.column_stack([xs, np.full(time_s.size, HALF_WIDTH_MM[side]), zs])


def markers_canonical(time_s: np.ndarray) -> dict[str, np.ndarray]:
    """Canonical-frame tracks of the pelvis and foot markers."""
    pelvis_x = 300.0 + 1200.0 * (time_s - 0.10) - 150.0
    points = {}
    for side, prefix in (("left", "L"), ("right", "R")):
        heel = _foot_heel_track(side, time_s)
        points[prefix + "HEE"] = heel
        points[prefix + "TOE"] = heel + [FOOT_LENGTH_MM, 0.0, -10.0]
        points[prefix + "ANK"] = heel + [50.0, 0.0, 40.0]
        points[prefix + "ASI"] = np.column_stack(
            [pelvis_x + 60, np.full_like(time_s, HALF_WIDTH_MM[side] * 1.4), np.full_like(time_s, 950.0)]
        )
        points[prefix + "PSI"] = np.column_stack(
            [pelvis_x - 120, np.full_like(time_s, HALF_WIDTH_MM[side] * 0.5), np.full_like(time_s, 980.0)]
        )
    return points


def plate_signals(k: int, side: str, t0: float, analog_s: np.ndarray):
    """Canonical-frame GRF (n, 3) on the body and COP (n, 3) of footprint k."""
    u = (analog_s - t0) / STANCE_S
    on = (u >= 0) & (u <= 1)
    grf = np.zeros((analog_s.size, 3))
    grf[on, 2] = PEAK_N * np.sin(np.pi * u[on])
    grf[on, 0] = 0.15 * PEAK_N * np.sin(2 * np.pi * u[on]) * -1.0
    cop = np.zeros((analog_s.size, 3))
    cop[:, 0] = footprint_x_mm(k) + np.clip(u, 0, 1) * FOOT_LENGTH_MM
    cop[:, 1] = HALF_WIDTH_MM[side]
    return grf, cop


def make_walk(
    orientation: str = "z-up +x",
    baseline_N: float = 0.0,
    with_plates: bool = True,
    two_feet_on_plate: bool = False,
    end_s: float = DURATION_S,
) -> SyntheticWalk:
    """A `Trial` of the synthetic walker (module docstring) in the lab `orientation`."""
    rotation = ORIENTATIONS[orientation]
    time_s = np.arange(int(end_s * MARKER_HZ)) / MARKER_HZ
    analog_s = np.arange(int(end_s * ANALOG_HZ)) / ANALOG_HZ
    points = markers_canonical(time_s)
    labels = tuple(points)
    markers = np.stack([points[name] @ rotation.T for name in labels], axis=1)
    plates, truth = [], []
    for k, (side, t0) in enumerate(CONTACTS if with_plates else ()):
        grf, cop = plate_signals(k, side, t0, analog_s)
        if two_feet_on_plate and k == 1:  # the right foot's previous print shares plate 2
            grf_r, cop_r = plate_signals(0, "right", CONTACTS[0][1], analog_s)
            total = grf + grf_r
            with np.errstate(invalid="ignore", divide="ignore"):
                w = np.where(total[:, 2:] > 0, grf[:, 2:] / total[:, 2:], 1.0)
            cop, grf = w * cop + (1 - w) * cop_r, total
        plates.append(
            _plate_record(
                k + 1, grf, cop, rotation, baseline_N if k == 1 else 0.0, wide=two_feet_on_plate and k == 1
            )
        )
        truth.append((side, t0, t0 + STANCE_S, k + 1))
    trial = Trial(
        source_format="c3d",
        marker_rate_hz=MARKER_HZ,
        marker_labels=labels,
        marker_descriptions=("",) * len(labels),
        markers_mm=markers,
        analog_rate_hz=ANALOG_HZ if with_plates else None,
        plates=tuple(plates),
        events=tuple(FileEvent(s, "foot_contact", t0) for s, t0 in CONTACTS),
        subject=SubjectParameters(mass_kg=PEAK_N / 9.81, height_mm=1750.0),
    )
    return SyntheticWalk(trial, tuple(truth))


def _plate_record(index, grf_body, cop, rotation, baseline_N, wide=False) -> PlateRecord:
    """Load on the plate in the lab, with the moment about the surface centre; + a baseline."""
    k = index - 1
    x0 = footprint_x_mm(k) - 150.0 - (STEP_MM if wide else 0.0)
    x1 = footprint_x_mm(k) + 350.0
    y0 = HALF_WIDTH_MM[CONTACTS[k][0]] - 200.0 - (200.0 if wide else 0.0)
    y1 = HALF_WIDTH_MM[CONTACTS[k][0]] + 200.0 + (200.0 if wide else 0.0)
    corners = np.array([[x1, y1, 0], [x0, y1, 0], [x0, y0, 0], [x1, y0, 0]], float)
    centre = corners.mean(axis=0)
    load = -grf_body
    moment = np.cross(cop - centre, load)  # no free moment
    load = load + np.array([0.0, 0.0, -baseline_N])  # a plate sitting at baseline_N
    return PlateRecord(
        index=index,
        force_N=load @ rotation.T,
        moment_Nmm=moment @ rotation.T,
        cop_mm=cop @ rotation.T,
        free_moment_Nmm=np.zeros_like(load),
        corners_mm=corners @ rotation.T,
        centre_mm=centre @ rotation.T,
    )


class Markers:
    """A MarkerSet stand-in: canonical name → (n_frames, 3) (the synthetic labels are canonical)."""

    def __init__(self, trial: Trial):
        self.labels = {label: label for label in trial.marker_labels}
        self.positions_mm = {label: trial.markers_mm[:, i] for i, label in enumerate(trial.marker_labels)}


def real_path(name: str):
    """A real trial from tests/data, else ../shared/data/real; skip (saying why) when neither has it.

    (Same rule as the root conftest's `real_trial_path`; a local copy because `conftest` may name a
    sub-folder's conftest module on sys.path.)"""
    from pathlib import Path

    import pytest

    repo = Path(__file__).resolve().parents[1]
    for folder in (repo / "tests" / "data", repo.parent / "shared" / "data" / "real"):
        if (folder / name).exists():
            return folder / name
    pytest.skip(f"{name} is not shipped in tests/data and ../shared/data/real is absent")
