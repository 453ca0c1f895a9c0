"""OpenSim files of a trial: markers as .trc, ground reaction forces per foot as .mot.

    trc_text(markers, rate_hz, axes, name) -> str
    mot_text(trial, gait, name) -> (str, warnings)

Both in OpenSim's ground frame: X forward (the walking direction), Y up, Z = X × Y (to the
subject's right), from gaitlab's detected lab axes, so a model walks forward whatever the lab's
orientation. Layouts as OpenSim documents them (and its example files subject01_walk1.trc /
subject01_walk1_grf.mot follow):

.trc (tab-separated): `PathFileType 4 (X/Y/Z) NAME`; the header names `DataRate CameraRate
NumFrames NumMarkers Units OrigDataRate OrigDataStartFrame OrigNumFrames` and their values;
`Frame# Time` then each marker label over its three columns; `X1 Y1 Z1 X2 …`; an empty line;
then one row per frame (frame numbers from 1, time s, coordinates mm). A gap is an empty cell.

.mot (OpenSim Storage): NAME, `version=1`, `nRows=`, `nColumns=`, `inDegrees=yes`, `endheader`,
then a tab-separated label row and one row per analog sample: time, then per foot (prefix `r_`,
`l_`) `ground_force_vx vy vz` (N, on the body), `ground_force_px py pz` (COP, m) and
`ground_torque_x y z` (the plates' free moment, N·m). A foot's force is the sum of the plates
its contacts are on (`gaitlab.pipeline.kinetics.foot_grf`); while it has no load its COP is 0
(OpenSim applies no force there). Where the force cannot be split between two feet on one plate
it is written as 0 and a warning says when.
"""

from __future__ import annotations

import numpy as np

from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.gait.analysis import GaitAnalysis
from gaitlab.pipeline.gait.axes import LabAxes
from gaitlab.pipeline.io.trial import Trial
from gaitlab.pipeline.kinematics.markers import MarkerSet
from gaitlab.pipeline.kinetics.foot_grf import contact_samples, foot_grf_N
from gaitlab.pipeline.kinetics.window_moments import foot_cop_mm

FOOT_PREFIX = {"right": "r_", "left": "l_"}


def opensim_basis(axes: LabAxes) -> np.ndarray:
    """(3, 3) rows = OpenSim X (forward), Y (up), Z (right) in lab coordinates."""
    forward, up = axes.progression_unit, axes.vertical_unit
    return np.stack([forward, up, np.cross(forward, up)])


def _number(value: float) -> str:
    return "" if not np.isfinite(value) else f"{value:.6f}"


def trc_text(markers: MarkerSet, rate_hz: float, axes: LabAxes, name: str) -> str:
    """The .trc file of the markers gaitlab recognised (`MarkerSet`: the file's labels, the
    positions of the canonical markers; model outputs such as Plug-in Gait's angles are not markers
    and are left out), module docstring."""
    labels = [markers.labels[canonical] for canonical in markers.positions_mm]
    if not labels:
        raise GaitlabError("the trial has no recognised markers: nothing to write as .trc")
    stacked = np.stack([np.asarray(p, float) for p in markers.positions_mm.values()], axis=1)
    xyz = stacked @ opensim_basis(axes).T  # (n_frames, n_markers, 3)
    n_frames = xyz.shape[0]
    rate = f"{rate_hz:.2f}"
    lines = [
        f"PathFileType\t4\t(X/Y/Z)\t{name}",
        "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames",
        f"{rate}\t{rate}\t{n_frames}\t{len(labels)}\tmm\t{rate}\t1\t{n_frames}",
        "Frame#\tTime\t" + "\t".join(f"{label}\t\t" for label in labels).rstrip("\t"),
        "\t\t" + "\t".join(f"X{i}\tY{i}\tZ{i}" for i in range(1, len(labels) + 1)),
        "",
    ]
    for frame in range(n_frames):
        cells = [str(frame + 1), f"{frame / rate_hz:.6f}"] + [_number(v) for v in xyz[frame].ravel()]
        lines.append("\t".join(cells))
    return "\n".join(lines) + "\n"


def mot_text(trial: Trial, gait: GaitAnalysis, name: str) -> tuple[str, list[str]]:
    """The .mot file of the GRF per foot at the analog rate (module docstring), and warnings."""
    if not gait.plates:
        raise GaitlabError("the trial has no force plates: there is no GRF to write as .mot")
    plate = gait.plates[0]
    time_s = plate.time_s
    basis = opensim_basis(gait.axes).T
    columns, labels, warnings = [time_s], ["time"], []
    torques = []
    for side, prefix in FOOT_PREFIX.items():
        force = foot_grf_N(side, time_s, gait.contacts, gait.plates, np.zeros(time_s.size, bool))
        unknown = ~np.isfinite(force).all(axis=1)
        if unknown.any():
            warnings.append(
                f"{side} foot: the GRF is unknown (two feet on one plate) for "
                f"{unknown.sum() / plate.rate_hz:.2f} s from {time_s[unknown][0]:.2f} s; written as 0"
            )
        force = np.where(unknown[:, None], 0.0, force)
        cop = foot_cop_mm(side, time_s, gait.contacts, gait.plates)
        cop = np.where(np.isfinite(cop).all(axis=1)[:, None] & ~unknown[:, None], cop, 0.0) / 1000.0
        columns += list((force @ basis).T) + list((cop @ basis).T)
        labels += [f"{prefix}ground_force_v{a}" for a in "xyz"] + [
            f"{prefix}ground_force_p{a}" for a in "xyz"
        ]
        torques.append((prefix, _free_moment_Nm(side, time_s, gait, unknown) @ basis))
    for prefix, torque in torques:
        columns += list(torque.T)
        labels += [f"{prefix}ground_torque_{a}" for a in "xyz"]
    table = np.column_stack(columns)
    head = [
        name,
        "version=1",
        f"nRows={table.shape[0]}",
        f"nColumns={table.shape[1]}",
        "inDegrees=yes",
        "endheader",
        "\t".join(labels),
    ]
    body = ["\t".join(f"{v:.6f}" for v in row) for row in table]
    return "\n".join(head + body) + "\n", warnings


def _free_moment_Nm(side: str, time_s: np.ndarray, gait: GaitAnalysis, unknown: np.ndarray) -> np.ndarray:
    """(n, 3) lab free moment of the plates `side`'s contacts are on, N·m; 0 elsewhere."""
    total = np.zeros((time_s.size, 3))
    for _, plate, inside, rows in contact_samples(side, time_s, gait.contacts, gait.plates):
        total[inside] += np.nan_to_num(plate.free_moment_Nmm[rows]) / 1000.0
    total[unknown] = 0.0
    return total
