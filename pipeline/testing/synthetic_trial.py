"""A synthetic walking trial with known answers, in any lab orientation.

    make_synthetic_trial(vertical="+z", progression="+x", ...) -> SyntheticTrial
    write_synthetic_c3d(synthetic, path)                        the Trial as a C3D (gaitlab.pipeline.io.c3d_writer)

Placement, public for other generators of recorded trials (`gaitlab.pipeline.testing.model_trial`):
    walk_to_lab(axes, offset_mm) -> (basis, to_lab)             the walk frame in the lab
    pelvis_markers(spec, t, hip_fu) -> (markers, hips)          Harrington-consistent pelvis markers
    lab_markers(pelvis, legs, labels, to_lab) -> (n, m, 3)      all markers, lab frame, in label order
    marker_labels(label_style, pelvis_posterior) -> {canonical: label}
    plate_record(index, grf, cop, centre, to_lab, basis)        a clean plate loaded by −GRF

How it is built (all lengths mm, in a body-aligned "walk" frame: f forward, u up, r = f × u to the
right; lab = offset + f·F + u·U + r·(F × U), F/U the lab unit vectors of progression/vertical):
- the hip (mean of both hip centres) moves forward at `speed_m_s` with a small surge and a vertical
  bob, lowest in double support; the pelvis tilts and turns (yaw) a few degrees;
- the pelvis markers are placed so that the Harrington 2007 regression (formulas.md §1) on them gives
  the true hip centres exactly: PW = |RASI − LASI|, PD = |mid-ASIS − mid-PSIS|, and the hips at
  O + R·(−0.24·PD − 9.9, −0.30·PW − 10.9, ±(0.33·PW + 7.3)) in the ISB pelvis frame;
- each foot is flat and still on the floor in stance (ankle fixed over its footprint; hip over the
  ankle at mid-stance) and swings between footprints on a smooth arc; the knee solves the two-link
  sagittal chain (thigh, shank lengths) with the knee forward;
- lateral and medial knee/ankle markers sit symmetrically about the true centres (so their midpoint
  is exact); MT1 is the true `met`; heel and toe markers are fixed on the foot;
- three force plates in a row, one footprint each (left, right, left stance on plates 1, 2, 3: clean),
  loaded by a known GRF (double-hump vertical, braking/propulsion, small medial force) acting at a
  COP that runs heel → MT1 along the foot; the load on the plate is −GRF, its moment about the
  surface centre (COP − centre) × F.
Timeline (default): left contacts 0.10 s (plate 1), right 0.65 s (plate 2), left toe-off 0.76 s,
left contacts plate 3 at 1.20 s, right toe-off 1.31 s, right contacts the floor 1.75 s, left toe-off
1.86 s; the trial lasts 1.9 s. The thesis's half cycle (lead on plate 2, trail leaving plate 1,
landing on plate 3, §6.3.6) is right-led, 0.65 → 0.76 → 1.20 s (`truth.cycle`); a detector may also
pick the left-led ones (`truth.other_cycles`). The file's own events list every contact and toe-off.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TypedDict

import numpy as np
from numpy.typing import ArrayLike

from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.gait.axes import LabAxes
from gaitlab.pipeline.io.c3d_writer import write_c3d
from gaitlab.pipeline.io.trial import EventKind, FileEvent, PlateRecord, Side, SubjectParameters, Trial

G_M_S2 = 9.81
FOOT_POINTS_MM = {"met": (140.0, -55.0), "heel": (-60.0, -50.0), "toe": (175.0, -55.0)}  # (f, u) from ankle
ANKLE_HEIGHT_MM = 75.0
ISB_NAMES = {
    "ASI": "IAS",
    "PSI": "IPS",
    "KNE": "FLE",
    "KNM": "FME",
    "ANK": "FAL",
    "MED": "TAM",
    "HEE": "FCC",
    "TOE": "FM2",
    "MT1": "FM1",
}


@dataclass(frozen=True)
class WalkSpec:
    """The gait the synthetic subject walks (defaults: a slow, plausible adult walk)."""

    duration_s: float = 1.9
    marker_rate_hz: float = 100.0
    analog_rate_hz: float = 1000.0
    speed_m_s: float = 1.0
    cycle_s: float = 1.1
    stance_fraction: float = 0.6
    first_left_contact_s: float = 0.10
    hip_height_mm: float = 900.0
    thigh_mm: float = 455.0
    shank_mm: float = 445.0
    pelvis_width_mm: float = 240.0
    pelvis_depth_mm: float = 160.0
    mass_kg: float = 70.0
    height_mm: float = 1750.0


class HalfCycle(TypedDict):
    """A half cycle of the synthetic walk (s from the trial start)."""

    lead_side: Side
    start_s: float
    toe_off_s: float
    end_s: float


@dataclass(frozen=True)
class SyntheticTruth:
    """What a correct pipeline must recover. Walk-frame arrays are (n_frames, 3) [f, u, r] mm."""

    time_s: np.ndarray
    axes: LabAxes
    floor_mm: float  # lab vertical coordinate of the floor
    walk_mm: dict[str, dict[str, np.ndarray]]  # side → hip/knee/ankle/met/heel/toe, walk frame
    lab_mm: dict[str, dict[str, np.ndarray]]  # the same in the lab frame
    grf_on_body_N: dict[int, np.ndarray]  # plate index → (n_analog, 3) lab GRF on the foot
    plate_side: dict[int, str]  # plate index → the foot loading it
    events: tuple[FileEvent, ...]
    cycle: HalfCycle  # the thesis's half cycle
    other_cycles: tuple[HalfCycle, ...]  # other half cycles a detector may rightly pick
    pelvis_width_mm: float
    pelvis_depth_mm: float
    mass_kg: float
    height_mm: float

    def hip_walk_mm(self) -> np.ndarray:
        """(n_frames, 3) the model's one hip: mean of the two hip centres."""
        return (self.walk_mm["left"]["hip"] + self.walk_mm["right"]["hip"]) / 2.0

    def sagittal_mm(
        self,
        frames: np.ndarray,
        hat_above_hip_mm: float = 0.0,
        lead_side: Side | None = None,
        origin_frame: int | None = None,
    ) -> dict[str, np.ndarray]:
        """Contract joint centres {name: (len(frames), 2)}: x from the lead heel at `origin_frame`
        (default frames[0], the window start), y from the floor."""
        lead = lead_side or self.cycle["lead_side"]
        trail: Side = "left" if lead == "right" else "right"
        origin_f = self.walk_mm[lead]["heel"][frames[0] if origin_frame is None else origin_frame, 0]

        def xy(points: np.ndarray) -> np.ndarray:
            return np.column_stack([points[frames, 0] - origin_f, points[frames, 1]])

        out = {"hip": xy(self.hip_walk_mm())}
        out["hat_cm"] = out["hip"] + np.array([0.0, hat_above_hip_mm])
        for role, side in (("lead", lead), ("trail", trail)):
            for point in ("met", "ankle", "knee"):
                out[f"{role}_{point}"] = xy(self.walk_mm[side][point])
        return out

    def segment_angles_deg(self, frames: np.ndarray, lead_side: Side | None = None) -> dict[str, np.ndarray]:
        """Contract segment angles, computed here as the argument of (Δy − iΔx) (an independent form)."""
        p = self.sagittal_mm(frames, hat_above_hip_mm=500.0, lead_side=lead_side)
        pairs = {
            "lead_foot": ("lead_met", "lead_ankle"),
            "lead_tibia": ("lead_ankle", "lead_knee"),
            "lead_femur": ("lead_knee", "hip"),
            "hat": ("hip", "hat_cm"),
            "trail_femur": ("trail_knee", "hip"),
            "trail_tibia": ("trail_ankle", "trail_knee"),
            "trail_foot": ("trail_met", "trail_ankle"),
        }
        return {
            name: np.degrees(np.angle((p[b][:, 1] - p[a][:, 1]) - 1j * (p[b][:, 0] - p[a][:, 0])))
            for name, (a, b) in pairs.items()
        }


@dataclass(frozen=True)
class SyntheticTrial:
    trial: Trial
    truth: SyntheticTruth
    spec: WalkSpec = field(default_factory=WalkSpec)


def walk_to_lab(axes: LabAxes, offset_mm: ArrayLike) -> tuple[np.ndarray, Callable[[np.ndarray], np.ndarray]]:
    """The walk frame in the lab: `basis` (3, 3), columns F, U, R (= F × U) in lab coordinates, and
    `to_lab(points)`, walk-frame points (…, 3) mm → lab mm, offset + f·F + u·U + r·R."""
    forward, up = axes.progression_unit, axes.vertical_unit
    if abs(forward @ up) > 1e-9:
        raise GaitlabError(
            f"progression {axes.progression} must be horizontal, not along the vertical {axes.vertical}"
        )
    basis = np.stack([forward, up, np.cross(forward, up)], axis=1)
    offset = np.asarray(offset_mm, float)

    def to_lab(points: ArrayLike) -> np.ndarray:
        return offset + np.asarray(points, float) @ basis.T

    return basis, to_lab


def _contacts(spec: WalkSpec, side: str) -> np.ndarray:
    """Contact times of one foot covering the trial and a cycle either side."""
    first = spec.first_left_contact_s + (0.0 if side == "left" else spec.cycle_s / 2.0)
    k = np.arange(-2, int(spec.duration_s / spec.cycle_s) + 3)
    return first + k * spec.cycle_s


def _hip_walk(spec: WalkSpec, t: np.ndarray) -> np.ndarray:
    """(n, 2) [f, u] of the mean hip: steady speed + surge, bob lowest in double support."""
    mid_stance = spec.first_left_contact_s + spec.stance_fraction * spec.cycle_s / 2.0
    phase = 2.0 * np.pi * (t - mid_stance) / (spec.cycle_s / 2.0)
    forward = 1000.0 * spec.speed_m_s * t + 8.0 * np.sin(phase)
    return np.column_stack([forward, spec.hip_height_mm + 15.0 * np.cos(phase)])


def _foot_walk(spec: WalkSpec, side: str, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(n, 2) ankle [f, u] and (n,) foot rotation (rad, anticlockwise) of one foot."""
    contacts = _contacts(spec, side)
    stance = spec.stance_fraction * spec.cycle_s
    prints = _hip_walk(spec, contacts + stance / 2.0)[:, 0]  # hip over ankle at mid-stance
    ankle = np.column_stack([np.zeros_like(t), np.full_like(t, ANKLE_HEIGHT_MM)])
    rotation = np.zeros_like(t)
    for k in range(contacts.size - 1):
        on = (t >= contacts[k]) & (t < contacts[k] + stance)
        ankle[on, 0] = prints[k]
        off = (t >= contacts[k] + stance) & (t < contacts[k + 1])
        s = (t[off] - contacts[k] - stance) / (contacts[k + 1] - contacts[k] - stance)
        ankle[off, 0] = prints[k] + (prints[k + 1] - prints[k]) * (s - np.sin(2 * np.pi * s) / (2 * np.pi))
        ankle[off, 1] = ANKLE_HEIGHT_MM + 60.0 * (1.0 - np.cos(2 * np.pi * s)) / 2.0
        rotation[off] = np.radians(12.0) * np.sin(np.pi * s)
    return ankle, rotation


def _knee_walk(hip: np.ndarray, ankle: np.ndarray, thigh_mm: float, shank_mm: float) -> np.ndarray:
    """(n, 2) knee of the two-link chain hip–knee–ankle, knee forward of the hip–ankle line."""
    reach = ankle - hip
    d = np.linalg.norm(reach, axis=1)
    if np.any(d >= thigh_mm + shank_mm) or np.any(d <= abs(thigh_mm - shank_mm)):
        raise GaitlabError("synthetic walk: the leg cannot reach the ankle; lower hip_height_mm or the speed")
    alpha = np.arccos((thigh_mm**2 + d**2 - shank_mm**2) / (2 * thigh_mm * d))
    e = reach / d[:, None]
    turned = np.column_stack(
        [e[:, 0] * np.cos(alpha) - e[:, 1] * np.sin(alpha), e[:, 0] * np.sin(alpha) + e[:, 1] * np.cos(alpha)]
    )
    return hip + thigh_mm * turned


def _pelvis_rotation(spec: WalkSpec, t: np.ndarray) -> np.ndarray:
    """(n, 3, 3) pelvis axes (x anterior, y up, z right) in walk coordinates: yaw ∘ anterior tilt."""
    tilt = np.radians(8.0 + 3.0 * np.sin(2 * np.pi * t / spec.cycle_s))
    yaw = np.radians(4.0 * np.sin(2 * np.pi * t / spec.cycle_s + 0.7))
    c, s = np.cos(-tilt), np.sin(-tilt)
    zero, one = np.zeros_like(t), np.ones_like(t)
    rz = np.stack([np.stack([c, -s, zero], 1), np.stack([s, c, zero], 1), np.stack([zero, zero, one], 1)], 1)
    cy, sy = np.cos(yaw), np.sin(yaw)
    ry = np.stack(
        [np.stack([cy, zero, sy], 1), np.stack([zero, one, zero], 1), np.stack([-sy, zero, cy], 1)], 1
    )
    return ry @ rz


def pelvis_markers(
    spec: WalkSpec, t: np.ndarray, hip_fu: np.ndarray
) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Pelvis markers {LASI, RASI, LPSI, RPSI, SACR: (n, 3)} and the two hip centres {side: (n, 3)},
    walk frame mm, for the mean hip `hip_fu` (n, 2) [f, u] at times `t` (n,) s: the pelvis of `spec`
    (width, depth) tilts and turns as in the synthetic walk, and the Harrington 2007 regression on
    these markers gives the two hip centres, whose mean is `hip_fu` exactly."""
    pw, pd = spec.pelvis_width_mm, spec.pelvis_depth_mm
    offsets = {"right": np.array([-0.24 * pd - 9.9, -0.30 * pw - 10.9, 0.33 * pw + 7.3])}
    offsets["left"] = offsets["right"] * np.array([1.0, 1.0, -1.0])
    rotation = _pelvis_rotation(spec, t)
    hip_mid = np.column_stack([hip_fu, np.zeros(len(t))])
    origin = hip_mid - rotation @ ((offsets["left"] + offsets["right"]) / 2.0)

    def place(local: ArrayLike) -> np.ndarray:
        return origin + rotation @ np.asarray(local, float)

    markers = {
        "RASI": place([0, 0, pw / 2]),
        "LASI": place([0, 0, -pw / 2]),
        "RPSI": place([-pd, 0, 45.0]),
        "LPSI": place([-pd, 0, -45.0]),
        "SACR": place([-pd, 0, 0]),
    }
    return markers, {side: place(offset) for side, offset in offsets.items()}


def _rotate(points_fu: tuple[float, float], angle: np.ndarray) -> np.ndarray:
    """(n, 2) a foot-fixed (f, u) offset turned anticlockwise by `angle` (rad)."""
    f, u = points_fu
    return np.column_stack([f * np.cos(angle) - u * np.sin(angle), f * np.sin(angle) + u * np.cos(angle)])


def _leg_walk(spec: WalkSpec, side: str, t: np.ndarray, hip_walk: np.ndarray) -> dict[str, np.ndarray]:
    """(n, 3) walk-frame hip, knee, ankle, met, heel, toe of one leg (leg in the plane r = const)."""
    sign = 1.0 if side == "right" else -1.0
    ankle, rotation = _foot_walk(spec, side, t)
    knee = _knee_walk(hip_walk[:, :2], ankle, spec.thigh_mm, spec.shank_mm)

    def at(points_fu: np.ndarray, r: float) -> np.ndarray:
        return np.column_stack([points_fu, np.full(len(t), sign * r)])

    leg = {"hip": hip_walk, "knee": at(knee, 95.0), "ankle": at(ankle, 90.0)}
    for name, r in (("met", 70.0), ("heel", 85.0), ("toe", 95.0)):
        leg[name] = at(ankle + _rotate(FOOT_POINTS_MM[name], rotation), r)
    return leg


def lab_markers(
    pelvis: dict[str, np.ndarray],
    legs: dict[str, dict[str, np.ndarray]],
    labels: dict[str, str],
    to_lab: Callable[[np.ndarray], np.ndarray],
) -> np.ndarray:
    """(n, len(labels), 3) lab markers in the order of `labels` (canonical → file label,
    `marker_labels`): the walk-frame pelvis markers (`pelvis_markers`), and per side of `legs`
    ({"left"/"right": {knee, ankle, heel, toe, met: (n, 3) walk mm}}) lateral/medial knee and ankle
    markers ±50/±35 mm about the centres and HEE, TOE, MT1 on the heel, toe and met."""
    walk_markers = dict(pelvis)
    for side in ("left", "right"):
        walk_markers.update(_leg_markers(legs[side], side))
    return np.stack([to_lab(walk_markers[c]) for c in labels], axis=1)


def _leg_markers(leg: dict[str, np.ndarray], side: str) -> dict[str, np.ndarray]:
    """Lateral/medial pairs symmetric about the true knee and ankle; foot markers as the points."""
    outward = np.array([0.0, 0.0, 1.0 if side == "right" else -1.0])
    s = "R" if side == "right" else "L"
    return {
        s + "KNE": leg["knee"] + 50.0 * outward,
        s + "KNM": leg["knee"] - 50.0 * outward,
        s + "ANK": leg["ankle"] + 35.0 * outward,
        s + "MED": leg["ankle"] - 35.0 * outward,
        s + "HEE": leg["heel"],
        s + "TOE": leg["toe"],
        s + "MT1": leg["met"],
    }


def _stance_grf(
    spec: WalkSpec,
    side: str,
    contact_s: float,
    t_analog: np.ndarray,
    leg_at: Callable[[str, float], np.ndarray],
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """GRF on the body (n_analog, 3) walk frame and its COP, for one stance on a plate."""
    stance = spec.stance_fraction * spec.cycle_s
    s = (t_analog - contact_s) / stance
    on = (s > 0) & (s < 1)
    weight = spec.mass_kg * G_M_S2
    grf = np.zeros((t_analog.size, 3))
    grf[on, 1] = weight * (1.15 * np.sin(np.pi * s[on]) + 0.3 * np.sin(3 * np.pi * s[on]))
    grf[on, 0] = -0.2 * weight * np.sin(2 * np.pi * s[on])
    grf[on, 2] = (-1.0 if side == "right" else 1.0) * 0.05 * weight * np.sin(np.pi * s[on])
    heel, met = leg_at("heel", contact_s + stance / 2), leg_at("met", contact_s + stance / 2)
    cop = np.empty((t_analog.size, 3))
    cop[:, 0] = heel[0] + np.clip(s, 0, 1) * (met[0] - heel[0])
    cop[:, 1] = 0.0
    cop[:, 2] = (heel[2] + met[2]) / 2.0
    return grf, cop, (heel + met) / 2.0


def plate_record(
    index: int,
    grf_walk_N: np.ndarray,
    cop_walk_mm: np.ndarray,
    centre_walk_mm: np.ndarray,
    to_lab: Callable[[np.ndarray], np.ndarray],
    basis: np.ndarray,
    half_f_mm: float = 250.0,
) -> PlateRecord:
    """A clean plate `index` loaded by −GRF: `grf_walk_N` (n_analog, 3) the GRF on the body acting
    at `cop_walk_mm` (n_analog, 3), walk frame; the moment about the surface centre (the floor point
    below `centre_walk_mm`) is (COP − centre) × F; no free moment; the surface 2·`half_f_mm` along
    the walk by 400 mm across. Lab frame by `walk_to_lab`'s `basis` and `to_lab`."""
    force = -(grf_walk_N @ basis.T)
    cop_lab = to_lab(cop_walk_mm)
    centre_lab = to_lab(centre_walk_mm * np.array([1.0, 0.0, 1.0]))
    moment = np.cross(cop_lab - centre_lab, force)
    return PlateRecord(
        index=index,
        force_N=force,
        moment_Nmm=moment,
        cop_mm=cop_lab,
        free_moment_Nmm=np.zeros_like(force),
        corners_mm=to_lab(_plate_corners_walk(centre_walk_mm, half_f=half_f_mm)),
        centre_mm=centre_lab,
    )


def _plate_corners_walk(centre: np.ndarray, half_f: float = 250.0, half_r: float = 200.0) -> np.ndarray:
    """(4, 3) surface corners, C3D order, so that the plate frame (ezc3d) is x = f, y = r, z = down."""
    f, r = np.array([half_f, 0, 0]), np.array([0, 0, half_r])
    floor_centre = centre * np.array([1.0, 0.0, 1.0])
    return np.stack([floor_centre + f + r, floor_centre - f + r, floor_centre - f - r, floor_centre + f - r])


def _plates(
    spec: WalkSpec,
    t: np.ndarray,
    t_analog: np.ndarray,
    legs: dict[str, dict[str, np.ndarray]],
    to_lab: Callable[[np.ndarray], np.ndarray],
    basis: np.ndarray,
) -> tuple[tuple[PlateRecord, ...], dict[int, np.ndarray], dict[int, str]]:
    """Plates 1–3 under the left, right, left stances from first_left_contact_s (thesis §6.3.6 layout)."""
    first = spec.first_left_contact_s
    layout = ((1, "left", first), (2, "right", first + spec.cycle_s / 2), (3, "left", first + spec.cycle_s))
    plates: list[PlateRecord] = []
    grf_lab: dict[int, np.ndarray] = {}
    plate_side: dict[int, str] = {}
    for index, side, contact_s in layout:

        def leg_at(name: str, time_s: float, side: str = side) -> np.ndarray:
            return np.array([np.interp(time_s, t, legs[side][name][:, k]) for k in range(3)])

        grf, cop, centre = _stance_grf(spec, side, contact_s, t_analog, leg_at)
        plates.append(plate_record(index, grf, cop, centre, to_lab, basis))
        grf_lab[index], plate_side[index] = grf @ basis.T, side
    return tuple(plates), grf_lab, plate_side


def _events(spec: WalkSpec) -> tuple[FileEvent, ...]:
    stance = spec.stance_fraction * spec.cycle_s
    events = []
    for side in ("left", "right"):
        for contact in _contacts(spec, side):
            kinds: tuple[tuple[EventKind, float], ...] = (
                ("foot_contact", contact),
                ("toe_off", contact + stance),
            )
            for kind, time_s in kinds:
                if 0.0 <= time_s <= spec.duration_s - 1.0 / spec.marker_rate_hz:
                    events.append(FileEvent(side=side, kind=kind, time_s=float(round(time_s, 6))))
    return tuple(sorted(events, key=lambda e: e.time_s))


def marker_labels(label_style: str, pelvis_posterior: str) -> dict[str, str]:
    """canonical → label written in the file, in file order: pelvis (LASI, RASI, then SACR for
    `pelvis_posterior` "sacrum" or LPSI, RPSI for "psis"), then each leg's KNE KNM ANK MED HEE TOE
    MT1, left first; `label_style` "pig" keeps the canonical names, "isb" writes L_FME …"""
    canon = ["LASI", "RASI"] + (["SACR"] if pelvis_posterior == "sacrum" else ["LPSI", "RPSI"])
    canon += [s + base for s in "LR" for base in ("KNE", "KNM", "ANK", "MED", "HEE", "TOE", "MT1")]
    if label_style == "pig":
        return {c: c for c in canon}
    if label_style == "isb":
        return {c: ("SACR" if c == "SACR" else f"{c[0]}_{ISB_NAMES[c[1:]]}") for c in canon}
    raise GaitlabError(f"label_style must be 'pig' or 'isb', got {label_style!r}")


def _cycles(spec: WalkSpec) -> tuple[HalfCycle, tuple[HalfCycle, ...]]:
    """The thesis's right-led half cycle (plates 1–2–3) and the two left-led ones around it."""
    stance = spec.stance_fraction * spec.cycle_s
    left, right = spec.first_left_contact_s, spec.first_left_contact_s + spec.cycle_s / 2

    def cycle(lead: Side, start: float, toe_off: float, end: float) -> HalfCycle:
        return {"lead_side": lead, "start_s": start, "toe_off_s": toe_off, "end_s": end}

    return (
        cycle("right", right, left + stance, left + spec.cycle_s),
        (
            cycle("left", left, right - spec.cycle_s + stance, right),
            cycle("left", left + spec.cycle_s, right + stance, right + spec.cycle_s),
        ),
    )


def make_synthetic_trial(
    vertical: str = "+z",
    progression: str = "+x",
    *,
    spec: WalkSpec | None = None,
    label_style: str = "pig",
    pelvis_posterior: str = "psis",
    lab_offset_mm: tuple[float, float, float] = (350.0, -420.0, 25.0),
    file_events: bool = True,
) -> SyntheticTrial:
    """A right-led synthetic walk in the lab orientation given (module docstring).

    `label_style` "pig" (LASI, LKNM, LMED, LMT1 …) or "isb" (L_IAS, L_FME, L_TAM, L_FM1 …);
    `pelvis_posterior` "psis" (LPSI/RPSI) or "sacrum" (one SACR marker at mid-PSIS);
    `lab_offset_mm` moves the whole scene in the lab (the floor is its vertical component).
    """
    spec = spec or WalkSpec()
    axes = LabAxes(vertical=vertical, progression=progression)
    basis, to_lab = walk_to_lab(axes, lab_offset_mm)
    offset = np.asarray(lab_offset_mm, float)
    n_frames = int(round(spec.duration_s * spec.marker_rate_hz))
    t = np.arange(n_frames) / spec.marker_rate_hz
    ratio = int(round(spec.analog_rate_hz / spec.marker_rate_hz))
    t_analog = np.arange(n_frames * ratio) / spec.analog_rate_hz
    pelvis, hips = pelvis_markers(spec, t, _hip_walk(spec, t))
    legs = {side: _leg_walk(spec, side, t, hips[side]) for side in ("left", "right")}
    labels = marker_labels(label_style, pelvis_posterior)
    plates, grf_lab, plate_side = _plates(spec, t, t_analog, legs, to_lab, basis)
    events = _events(spec)
    trial = Trial(
        source_format="c3d",
        marker_rate_hz=spec.marker_rate_hz,
        marker_labels=tuple(labels.values()),
        marker_descriptions=("",) * len(labels),
        markers_mm=lab_markers(pelvis, legs, labels, to_lab),
        analog_rate_hz=spec.analog_rate_hz,
        plates=plates,
        events=events if file_events else (),
        subject=SubjectParameters(
            mass_kg=spec.mass_kg,
            height_mm=spec.height_mm,
            leg_length_left_mm=900.0,
            leg_length_right_mm=900.0,
        ),
    )
    cycle, other_cycles = _cycles(spec)
    truth = SyntheticTruth(
        time_s=t,
        axes=axes,
        floor_mm=float(offset @ axes.vertical_unit),
        walk_mm=legs,
        lab_mm={side: {k: to_lab(v) for k, v in leg.items()} for side, leg in legs.items()},
        grf_on_body_N=grf_lab,
        plate_side=plate_side,
        events=events,
        cycle=cycle,
        other_cycles=other_cycles,
        pelvis_width_mm=spec.pelvis_width_mm,
        pelvis_depth_mm=spec.pelvis_depth_mm,
        mass_kg=spec.mass_kg,
        height_mm=spec.height_mm,
    )
    return SyntheticTrial(trial=trial, truth=truth, spec=spec)


def write_synthetic_c3d(synthetic: SyntheticTrial, path: str | os.PathLike[str]) -> None:
    """Write the synthetic Trial with the IO engineer's `gaitlab.pipeline.io.c3d_writer.write_c3d`."""
    write_c3d(synthetic.trial, path)


AXIS_CASES = tuple((v, p) for v in ("+z", "+y") for p in ("+x", "-x", "+y", "-y", "+z", "-z") if p[1] != v[1])
