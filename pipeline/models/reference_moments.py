"""Plausible joint-moment nodes for the ladder models from Winter's normal-gait means (thesis §4.5.1).

The thesis starts its optimiser from "the experimental data" (Winter 1979, 1991): 21 nodes per joint
over single support, 6 over double support. Here the nodes are Winter's normal-cadence net joint
moments (pipeline/normative/data/Winter_normal.csv, N·m/kg, extensor and plantarflexor positive),
times the body mass, mapped onto the ladder's joints and signs, with the gait-cycle percentages of
the phase stretched onto the model's phase duration:

    single support  stance leg 12 → 50 % of the cycle (opposite toe-off → opposite contact),
                    swing leg 62 → 100 %
    double support  lead leg 0 → 12 %, trailing leg 50 → 62 %

Sign mapping to the contract's joint moments (M_j turns segment j−1 anticlockwise, segment j
clockwise; progression to the right): a plantarflexor moment turns the stance tibia anticlockwise
(M_ankle = −plantarflexor), a knee extensor the stance tibia anticlockwise and the femur clockwise
(M_knee = +extensor), a hip extensor the HAT anticlockwise (M_hip = −extensor); along the swing leg
(chain from the hip outward) the signs flip: M_hip = +extensor, M_knee = −extensor, M_ankle =
+plantarflexor. These are starting values, not a fit: they do not make an unstable open-loop chain
track Winter's angles (see ../shared/reference/README.md on the fitting problem).
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from gaitlab.pipeline.models.description import LadderModel

WINTER_CSV = Path(__file__).resolve().parents[1] / "normative" / "data" / "Winter_normal.csv"
COLUMNS = {"hip": 9, "knee": 10, "ankle": 11}  # N·m/kg in Winter_normal.csv

# joint name → (Winter joint, sign, leg) ; leg "stance"/"lead" or "swing"/"trail"
JOINT_MAP = {
    "ankle": ("ankle", -1.0, "stance"),
    "knee": ("knee", 1.0, "stance"),
    "hip": ("hip", -1.0, "stance"),
    "stance_ankle": ("ankle", -1.0, "stance"),
    "stance_knee": ("knee", 1.0, "stance"),
    "stance_hip": ("hip", -1.0, "stance"),
    "swing_hip": ("hip", 1.0, "swing"),
    "swing_knee": ("knee", -1.0, "swing"),
    "swing_ankle": ("ankle", 1.0, "swing"),
    "lead_ankle": ("ankle", -1.0, "stance"),
    "lead_knee": ("knee", 1.0, "stance"),
    "lead_hip": ("hip", -1.0, "stance"),
    "trail_hip": ("hip", 1.0, "swing"),
    "trail_knee": ("knee", -1.0, "swing"),
    "trail_ankle": ("ankle", 1.0, "swing"),
}
PERCENT_RANGES = {
    "single_support": {"stance": (12.0, 50.0), "swing": (62.0, 100.0)},
    "double_support": {"stance": (0.0, 12.0), "swing": (50.0, 62.0)},
}


def winter_moments_per_kg() -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """(percent (51,), {"hip"|"knee"|"ankle": N·m/kg (51,)}) from Winter_normal.csv."""
    rows = []
    with WINTER_CSV.open(encoding="utf-8-sig") as handle:
        for row in csv.reader(handle):
            if len(row) > 11 and row[0].strip().isdigit():
                rows.append(row)
    percent = np.array([float(r[1]) for r in rows])
    return percent, {name: np.array([float(r[c]) for r in rows]) for name, c in COLUMNS.items()}


def reference_moment_nodes(
    model: LadderModel, n_nodes: int | None = None, duration_s: float | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """(times_s (m,), nodes_Nm (m, n)) for the model's free joints (0 elsewhere)."""
    double = model.name == "ds"
    n_nodes = n_nodes or (6 if double else 21)
    duration = duration_s or model.duration_s
    ranges = PERCENT_RANGES["double_support" if double else "single_support"]
    percent, per_kg = winter_moments_per_kg()
    mass = float(np.sum(model.chain.arrays().m_kg))
    times = np.linspace(0.0, duration, n_nodes)
    nodes = np.zeros((n_nodes, model.n))
    for j, name in enumerate(model.joint_names):
        if not model.free_moments[j] or name not in JOINT_MAP:
            continue
        joint, sign, leg = JOINT_MAP[name]
        lo, hi = ranges[leg]
        nodes[:, j] = sign * mass * np.interp(np.linspace(lo, hi, n_nodes), percent, per_kg[joint])
    return times, nodes
