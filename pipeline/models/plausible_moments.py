"""Moment nodes that carry the single-support models through their whole phase (a small offline fit).

Winter's net joint moments as nodes (`reference_moments`) do not keep an open-loop chain up: the
chain is unstable (README: eigenvalue ≈ +26 s⁻¹), so it falls within 0.16–0.33 s. To show every model
running its full phase from its Winter initial state, this module fits the nodes once, offline, and
stores them in `plausible_moments.json` next to it. The fit:

- starts from Winter's nodes (21 per free joint over the phase, thesis §4.5.1);
- runs the model's phases on the engine (`gaitlab.pipeline.models.ladder.simulate_model`);
- uses scipy least squares on three kinds of residual:
  - segment angles against Winter's mean single-support segment angles (from the joint angles, HAT
    upright; the stance foot is free, so heel rise happens by itself), per 5°, every 10 ms;
  - a smoothness prior: second differences of the nodes per 5 N·m (README: "a weak smoothness prior
    … ~5 N·m");
  - a pull back to Winter's nodes per 50 N·m;
- lengthens the horizon step by step (0.06, 0.12 … 0.36 s), so that single shooting does not stall.
- Model 3 (no ankle) gets a looser angle SD (10°) and a weaker pull (500 N·m): `FIT_SETTINGS`.

Samples after an early stop count as 10 SD each.

This is a demonstration that the ladder runs, not the thesis's fit (see the fit issue: multiple
shooting, regularised). Regenerate with `python -m gaitlab.pipeline.models.plausible_moments`.

    plausible_moment_nodes(name) -> (times_s (21,), nodes_Nm (21, n))    from the stored file
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.optimize import least_squares

from gaitlab.pipeline.dynamics.moment_splines import MomentSchedule
from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.models.description import LadderModel
from gaitlab.pipeline.models.ladder import build, simulate_model
from gaitlab.pipeline.models.reference_moments import WINTER_CSV, reference_moment_nodes

STORE = Path(__file__).with_name("plausible_moments.json")
MODELS = ("model3", "model3.1", "model4", "model5")
CHECK_S = 0.01
ANGLE_SD_RAD = math.radians(5.0)
SMOOTH_NM, PRIOR_NM = 5.0, 50.0


def plausible_moment_nodes(name: str) -> tuple[np.ndarray, np.ndarray]:
    """The stored nodes for ladder model `name` (one of MODELS)."""
    stored = json.loads(STORE.read_text(encoding="utf-8"))
    if name not in stored["models"]:
        raise GaitlabError(f"no stored plausible moments for {name!r}; have {', '.join(stored['models'])}")
    entry = stored["models"][name]
    return np.array(entry["times_s"]), np.array(entry["nodes_Nm"])


def winter_segment_angles_rad(model: LadderModel, time_s: np.ndarray) -> np.ndarray:
    """(k, n) chain angles of Winter's mean single support (stance 12→50 %, swing 62→100 % of the
    cycle) stretched onto the model's phase; the stance foot's column is NaN (not tracked)."""
    with WINTER_CSV.open(encoding="utf-8-sig") as handle:
        rows = [r for r in csv.reader(handle) if len(r) > 11 and r[0].strip().isdigit()]
    percent = np.array([float(r[1]) for r in rows])
    joint = {
        name: CubicSpline(percent, [float(r[c]) for r in rows])
        for name, c in (("hip", 4), ("knee", 5), ("ankle", 6))
    }
    fraction = np.asarray(time_s) / model.duration_s

    def at(name: str, lo: float, hi: float) -> np.ndarray:
        return np.radians(joint[name](lo + (hi - lo) * fraction))

    femur, swing_femur = at("hip", 12, 50), at("hip", 62, 100)
    tibia, swing_tibia = femur - at("knee", 12, 50), swing_femur - at("knee", 62, 100)
    flat = float(model.extras.get("foot_flat_rad", 0.0))
    values = {
        "shank_foot": tibia,
        "thigh": femur,
        "stance_foot": np.full_like(femur, np.nan),
        "stance_tibia": tibia,
        "stance_femur": femur,
        "hat": np.zeros_like(femur),
        "swing_femur": swing_femur,
        "swing_tibia": swing_tibia,
        "swing_foot": swing_tibia + flat + at("ankle", 62, 100),
    }
    return np.stack(
        [values[s] + model.angle_offset_rad[i] for i, s in enumerate(model.segment_names)], axis=1
    )


# Model 3 (no ankle, a point pivot) cannot follow Winter's tibia and keep the pull to Winter's
# moments; it gets a looser angle SD and a weaker pull (the thesis also found it poor, §4.6.1).
FIT_SETTINGS = {"model3": (math.radians(10.0), 500.0)}


def _residuals(
    x: np.ndarray,
    model: LadderModel,
    free: np.ndarray,
    times: np.ndarray,
    prior: np.ndarray,
    horizon_s: float,
    target: np.ndarray,
    checks: np.ndarray,
    sd_rad: float = ANGLE_SD_RAD,
    prior_nm: float = PRIOR_NM,
) -> np.ndarray:
    nodes = np.zeros_like(prior)
    nodes[:, free] = x.reshape(len(times), -1)
    sim = simulate_model(model, moments=MomentSchedule.from_nodes(times, nodes), duration_s=horizon_s)
    tracked = ~np.isnan(target[0])
    k = np.minimum(np.round(checks / 1e-3).astype(int), len(sim.time_s) - 1)
    error = (sim.theta_rad[k][:, tracked] - target[:, tracked]) / sd_rad
    error[checks > sim.time_s[-1] + 1e-9] = 10.0  # the run stopped early
    smooth = np.diff(nodes[:, free], 2, axis=0) / SMOOTH_NM
    pull = (nodes[:, free] - prior[:, free]) / prior_nm
    return np.concatenate([error.ravel(), smooth.ravel(), pull.ravel()])


def fit(name: str, max_nfev: int = 30) -> dict[str, Any]:
    """The nodes of model `name` fitted (module docstring), as stored in the JSON file."""
    model = build(name)
    times, prior = reference_moment_nodes(model)
    free = np.flatnonzero(model.free_moments)
    x = prior[:, free].ravel()
    sd_rad, prior_nm = FIT_SETTINGS.get(name, (ANGLE_SD_RAD, PRIOR_NM))
    for horizon in np.linspace(0.06, model.duration_s, 6):
        checks = np.arange(CHECK_S, horizon + 1e-9, CHECK_S)
        target = winter_segment_angles_rad(model, checks)
        result = least_squares(
            _residuals,
            x,
            args=(model, free, times, prior, horizon, target, checks, sd_rad, prior_nm),
            max_nfev=max_nfev,
            x_scale=20.0,
            diff_step=1e-4,
        )
        x = result.x
    nodes = np.zeros_like(prior)
    nodes[:, free] = x.reshape(len(times), -1)
    return {
        "times_s": times.tolist(),
        "nodes_Nm": np.round(nodes, 6).tolist(),
        "cost": float(result.cost),
        "joint_names": list(model.joint_names),
    }


def main() -> int:
    models: dict[str, dict[str, Any]] = {}
    stored = {
        "description": "moment nodes from gaitlab.pipeline.models.plausible_moments (see its docstring)",
        "models": models,
    }
    for name in MODELS:
        models[name] = fit(name)
        print(f"{name}: cost {models[name]['cost']:.3g}", flush=True)
    STORE.write_text(json.dumps(stored, indent=1), encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
