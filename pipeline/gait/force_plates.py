"""Force plates: baseline-corrected ground reaction force, centre of pressure and free moment.

From each `PlateRecord` (load ON the plate, lab frame, moment about the surface centre) this makes a
`PlateForces`: the GRF on the body (= −load), with each plate's unloaded baseline removed, the COP
recomputed from the corrected force and moment where the surface centre is known, and the free
moment. Shapes: n_analog samples, time first. Units: N, N·mm, mm.

Baseline: some plates sit at 10–70 N unloaded (amplifier drift, a plate not zeroed between trials).
The vertical load is cut into 50 ms windows; the *quiet unloaded* windows are those whose median lies
within 50 N of the lowest window median (a foot loads a plate by hundreds of N) and whose spread is
small (≤ 5× the quietest window's spread + 1 N, so loading/unloading ramps are excluded). The baseline
of every force and moment channel is the median of those windows' means. A plate with no unloaded
stretch (lowest window median above 100 N) is taken as loaded throughout: baseline 0, and said so.

COP (thesis §6.3.7 uses the plate COP; formula as c3d.org type 2/ezc3d, written frame-free): with the
plate's upward unit normal n, the moment about the surface centre M and the force F,
M = r × F + T n with r ⟂ n gives r = (n × M) / (n · F) and T = (M − r × F) · n.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from gaitlab.pipeline.gait.axes import LabAxes
from gaitlab.pipeline.io.trial import PlateRecord, Trial

WINDOW_S = 0.05
UNLOADED_MARGIN_N = 50.0
LOADED_THROUGHOUT_N = 100.0
COP_MIN_FORCE_N = 10.0
CENTRE_SCATTER_MM = 1.0


@dataclass(frozen=True)
class Baseline:
    """What was removed from one plate: the unloaded load-on-plate level and how it was found."""

    force_N: np.ndarray  # (3,) lab, load on plate
    moment_Nmm: np.ndarray  # (3,) lab, about the surface centre
    n_windows: int  # quiet unloaded windows used (0: none found, baseline 0)
    description: str  # one line for warnings / documentation


@dataclass(frozen=True)
class PlateForces:
    """One plate after baseline correction, in the lab frame, on the body."""

    index: int  # 1-based, as numbered in the file
    rate_hz: float  # analog rate
    grf_N: np.ndarray  # (n_analog, 3) force ON THE BODY, baseline removed
    cop_mm: np.ndarray  # (n_analog, 3) NaN where the vertical force < COP_MIN_FORCE_N
    free_moment_Nmm: np.ndarray  # (n_analog, 3) along the plate normal, on the body
    vertical_N: np.ndarray  # (n_analog,) GRF component along up (positive when loaded)
    corners_mm: np.ndarray | None  # (4, 3) lab, None when unknown (CSV)
    centre_mm: np.ndarray | None  # (3,) lab surface centre, None when unknown
    surface_height_mm: float | None  # plate surface along the up axis, None when unknown
    baseline: Baseline
    sign_flipped: bool = False  # the file stored the reaction, not the load: negated here

    @property
    def time_s(self) -> np.ndarray:
        """(n_analog,) time of each analog sample from the file's first frame."""
        return np.arange(self.grf_N.shape[0]) / self.rate_hz


def plate_forces(trial: Trial, axes: LabAxes) -> tuple[PlateForces, ...]:
    """All plates of `trial`, baseline-corrected; () when the trial has no plates or no analog rate.

    `PlateRecord.force_N` is the load on the plate (it points down under a foot). A file whose
    loaded plates point up (a reader or export that stored the reaction) is negated, force and
    moments alike, and the plates say so (`sign_flipped`).
    """
    if not trial.plates or not trial.analog_rate_hz:
        return ()
    plates = trial.plates
    flipped = _stores_reaction(plates, axes.vertical_unit)
    if flipped:
        plates = tuple(
            dataclasses.replace(
                p,
                force_N=-np.asarray(p.force_N, float),
                moment_Nmm=-np.asarray(p.moment_Nmm, float),
                free_moment_Nmm=-np.asarray(p.free_moment_Nmm, float),
            )
            for p in plates
        )
    return tuple(
        dataclasses.replace(correct_plate(plate, float(trial.analog_rate_hz), axes), sign_flipped=flipped)
        for plate in plates
    )


def _stores_reaction(plates: tuple[PlateRecord, ...], up: np.ndarray) -> bool:
    """True when the loaded samples' force points up in sum (the reaction, not the load)."""
    total = 0.0
    for plate in plates:
        vertical = np.nan_to_num(np.asarray(plate.force_N, float)) @ up
        total += float(vertical[np.abs(vertical) > LOADED_THROUGHOUT_N].sum())
    return total > 0


def correct_plate(plate: PlateRecord, rate_hz: float, axes: LabAxes) -> PlateForces:
    """Baseline removal, GRF sign, COP and free moment of one `PlateRecord`."""
    up = axes.vertical_unit
    load = np.nan_to_num(np.asarray(plate.force_N, dtype=float))
    moment = np.nan_to_num(np.asarray(plate.moment_Nmm, dtype=float))
    baseline = estimate_baseline(load, moment, up, rate_hz)
    normal = plate_normal(plate.corners_mm, up)
    centre = plate.centre_mm
    if centre is None:
        centre = centre_from_cop(np.asarray(plate.cop_mm, float), moment, load, normal)
    load = load - baseline.force_N
    moment = moment - baseline.moment_Nmm
    grf = -load
    vertical = grf @ up
    if centre is not None:
        cop, free = _cop_and_free_moment(-moment, grf, normal, np.asarray(centre, float))
    else:
        cop = np.asarray(plate.cop_mm, dtype=float).copy()
        free = -np.nan_to_num(np.asarray(plate.free_moment_Nmm, dtype=float))
    cop[vertical < COP_MIN_FORCE_N] = np.nan
    return PlateForces(
        index=int(plate.index),
        rate_hz=rate_hz,
        grf_N=grf,
        cop_mm=cop,
        free_moment_Nmm=free,
        vertical_N=vertical,
        corners_mm=plate.corners_mm,
        centre_mm=centre,
        surface_height_mm=_surface_height(plate.corners_mm, centre, up),
        baseline=baseline,
    )


def estimate_baseline(load_N: np.ndarray, moment_Nmm: np.ndarray, up: np.ndarray, rate_hz: float) -> Baseline:
    """Unloaded level of a plate from its quiet unloaded 50 ms windows (see module docstring).

    `load_N`, `moment_Nmm`: (n_analog, 3) load on the plate; `up`: (3,) unit vector.
    """
    width = max(int(round(WINDOW_S * rate_hz)), 2)
    n_windows = load_N.shape[0] // width
    zero = Baseline(np.zeros(3), np.zeros(3), 0, "no baseline removed (too few samples)")
    if n_windows < 1:
        return zero
    cut = n_windows * width
    channels = np.concatenate([load_N[:cut], moment_Nmm[:cut]], axis=1).reshape(n_windows, width, 6)
    down_load = -(channels[:, :, :3] @ up)  # (n_windows, width) load along down
    level = np.median(down_load, axis=1)
    spread = np.std(down_load, axis=1)
    if level.min() > LOADED_THROUGHOUT_N:
        return Baseline(
            np.zeros(3),
            np.zeros(3),
            0,
            f"no unloaded stretch (lowest 50 ms level {level.min():.0f} N): "
            "loaded throughout, no baseline removed",
        )
    quiet = (level < level.min() + UNLOADED_MARGIN_N) & (spread <= 5 * spread.min() + 1.0)
    values = np.median(channels[quiet].mean(axis=1), axis=0)
    return Baseline(
        values[:3],
        values[3:],
        int(quiet.sum()),
        f"median of {int(quiet.sum())} quiet unloaded 50 ms windows "
        f"({quiet.sum() * width / rate_hz:.2f} s): {-(values[:3] @ up) + 0.0:.1f} N vertical",
    )


def plate_normal(corners_mm: np.ndarray | None, up: np.ndarray) -> np.ndarray:
    """(3,) upward unit normal of the plate surface from its corners; `up` when unknown/degenerate."""
    if corners_mm is None:
        return up
    corners = np.asarray(corners_mm, dtype=float)
    normal = np.cross(corners[2] - corners[0], corners[3] - corners[1])
    length = np.linalg.norm(normal)
    if not np.isfinite(length) or length == 0.0:
        return up
    normal = normal / length
    return normal if normal @ up >= 0 else -normal


def _cop_and_free_moment(
    moment_Nmm: np.ndarray, force_N: np.ndarray, normal: np.ndarray, centre_mm: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """COP (n,3) and free moment (n,3) from the wrench about the surface centre (module docstring)."""
    along = force_N @ normal
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.cross(normal, moment_Nmm) / along[:, None]
    torque = np.einsum("ij,j->i", moment_Nmm - np.cross(r, force_N), normal)
    return centre_mm + r, torque[:, None] * normal


def centre_from_cop(
    cop_mm: np.ndarray, moment_Nmm: np.ndarray, force_N: np.ndarray, normal: np.ndarray
) -> np.ndarray | None:
    """(3,) surface centre implied by a file's COP and its moment (CSV: no corners), or None.

    Inverts r = (n × M)/(n · F): centre = COP − r at every well-loaded sample (> 100 N). Accepted
    only when those estimates agree within CENTRE_SCATTER_MM (then the moment really is about the
    surface centre and the COP can be recomputed after the baseline removal); else None.
    """
    along = force_N @ normal
    loaded = (np.abs(along) > LOADED_THROUGHOUT_N) & np.isfinite(cop_mm).all(axis=1)
    if loaded.sum() < 10:
        return None
    r = np.cross(normal, moment_Nmm[loaded]) / along[loaded, None]
    estimates = cop_mm[loaded] - r
    centre = np.median(estimates, axis=0)
    scatter = np.median(np.linalg.norm(estimates - centre, axis=1))
    return centre if scatter < CENTRE_SCATTER_MM else None


def _surface_height(
    corners_mm: np.ndarray | None, centre_mm: np.ndarray | None, up: np.ndarray
) -> float | None:
    if corners_mm is not None:
        return float(np.mean(np.asarray(corners_mm, float) @ up))
    if centre_mm is not None:
        return float(np.asarray(centre_mm, float) @ up)
    return None
