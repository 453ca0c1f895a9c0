"""The thesis's model ladder as a TABLE (name → builder + phase sequence), not a class per model.

    LADDER          name → ModelSpec (segment names, the thesis's and Winter's segment tables, the
                    assembler that makes the `LadderModel`; `gaitlab.pipeline.models` lists them)
    build(name, segments=None, *, height_m=None, mass_kg=None, lengths_m=None) -> LadderModel
    model_names() -> the table's names
    simulate_model(model, theta0_rad=None, omega0_rad_s=None, moments=None, duration_s=None,
                   dt_s=1e-3, *, method="rk4", stop_when_unloaded=True) -> Simulation

One model's description (LadderModel) is `gaitlab.pipeline.models.description`; its phases are the
engine's (`gaitlab.pipeline.dynamics.phases.Phase`), run by `dynamics.phases.simulate_phases`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from gaitlab.pipeline.dynamics.chain_model import Segment
from gaitlab.pipeline.dynamics.moment_splines import MomentSchedule
from gaitlab.pipeline.dynamics.phases import simulate_phases
from gaitlab.pipeline.dynamics.simulation import Simulation
from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.models import double_support, inverted_pendulum, single_support
from gaitlab.pipeline.models.description import LadderModel


@dataclass(frozen=True)
class ModelSpec:
    """One row of the ladder table: how to build the model from segment parameters."""

    name: str
    segment_names: tuple[str, ...]
    thesis_segments: Callable[[], dict[str, Segment]]  # the thesis's own table
    winter_segments: Callable[..., dict[str, Segment]]  # (height_m, mass_kg, lengths_m)
    assemble: Callable[[dict[str, Segment]], LadderModel]
    summary: str


LADDER: dict[str, ModelSpec] = {
    "model1": ModelSpec(
        "model1",
        inverted_pendulum.SEGMENT_NAMES,
        inverted_pendulum.thesis_segments,
        inverted_pendulum.winter_segments,
        inverted_pendulum.assemble_model1,
        "inverted pendulum with leg mass (1 DOF)",
    ),
    "model2": ModelSpec(
        "model2",
        inverted_pendulum.SEGMENT_NAMES,
        inverted_pendulum.thesis_segments,
        inverted_pendulum.winter_segments,
        inverted_pendulum.assemble_model2,
        "inverted pendulum + HAT held upright by the hip moment (1 DOF)",
    ),
    "model3": ModelSpec(
        "model3",
        single_support.MODEL3_SEGMENTS,
        single_support.thesis_model3_segments,
        single_support.winter_model3_segments,
        single_support.assemble_model3,
        "shank/foot, thigh, HAT (3 DOF)",
    ),
    "model3.1": ModelSpec(
        "model3.1",
        single_support.STANCE_SEGMENTS,
        single_support.thesis_stance_segments,
        single_support.winter_stance_segments,
        single_support.assemble_model3_1,
        "static foot + tibia, femur, HAT (3 DOF)",
    ),
    "model4": ModelSpec(
        "model4",
        single_support.STANCE_SEGMENTS,
        single_support.thesis_stance_segments,
        single_support.winter_stance_segments,
        single_support.assemble_model4,
        "foot flat → heel rise + tibia, femur, HAT (4 DOF)",
    ),
    "model5": ModelSpec(
        "model5",
        single_support.MODEL5_SEGMENTS,
        single_support.thesis_model5_segments,
        single_support.winter_model5_segments,
        single_support.assemble_model5,
        "Model 4 + swing leg (7 DOF)",
    ),
    "ds": ModelSpec(
        "ds",
        double_support.SEGMENT_NAMES,
        double_support.thesis_segments,
        double_support.winter_segments,
        double_support.assemble,
        "double support: 8 segments, massless trailing toe, phases 1–3 (7 DOF)",
    ),
}


def model_names() -> tuple[str, ...]:
    return tuple(LADDER)


def build(
    name: str,
    segments: Mapping[str, Segment] | None = None,
    *,
    height_m: float | None = None,
    mass_kg: float | None = None,
    lengths_m: Mapping[str, float] | None = None,
) -> LadderModel:
    """Build ladder model `name` ("model1" … "model5", "model3.1", "ds").

    segments: explicit parameters by segment name (see `gaitlab.pipeline.models.LADDER[name].segment_names`);
    else height_m and mass_kg (and optionally measured lengths_m {foot, tibia, femur, hat} in m):
    Winter's Table A.1 via `gaitlab.pipeline.body.anthropometry`; else the thesis's own table for its 1.80 m,
    80 kg subject (Tables 3.1, 4.1–4.4).
    """
    spec = LADDER.get(name)
    if spec is None:
        raise GaitlabError(f"unknown model {name!r}; choose one of {', '.join(LADDER)} (or 'chain')")
    if segments is not None:
        missing = [s for s in spec.segment_names if s not in segments]
        if missing:
            raise GaitlabError(
                f"model {name!r} needs segments {', '.join(spec.segment_names)}; missing {', '.join(missing)}"
            )
        table = {s: segments[s] for s in spec.segment_names}
    elif height_m is not None or mass_kg is not None or lengths_m is not None:
        table = spec.winter_segments(*_checked_subject(height_m, mass_kg), lengths_m)
    else:
        table = spec.thesis_segments()
    return spec.assemble(table)


def _checked_subject(height_m: float | None, mass_kg: float | None) -> tuple[float, float]:
    if height_m is None or mass_kg is None:
        raise GaitlabError("give both height_m and mass_kg (or explicit segments)")
    if not (np.isfinite(height_m) and 0.5 < height_m < 2.6):
        raise GaitlabError(f"height_m={height_m} is not a plausible standing height (0.5–2.6 m)")
    if not (np.isfinite(mass_kg) and 5.0 < mass_kg < 400.0):
        raise GaitlabError(f"mass_kg={mass_kg} is not a plausible body mass (5–400 kg)")
    return float(height_m), float(mass_kg)


def simulate_model(
    model: LadderModel,
    theta0_rad: ArrayLike | None = None,
    omega0_rad_s: ArrayLike | None = None,
    moments: MomentSchedule | None = None,
    duration_s: float | None = None,
    dt_s: float = 1e-3,
    *,
    method: str = "rk4",
    stop_when_unloaded: bool = True,
) -> Simulation:
    """Run the model's phases in sequence (the engine's `simulate_phases`) from its own initial state
    and for its own duration unless given. Only the model's free joint moments are applied (the
    others are zeroed: the ground pivot, Model 2's hip, whose moments the holds compute).
    `stop_when_unloaded=False` keeps the contacts bilateral (for optimisers): no unloaded stop."""
    schedule = MomentSchedule.zeros(model.n) if moments is None else moments
    if schedule.n_joints != model.n:
        raise GaitlabError(
            f"moments: {schedule.n_joints} joints given, model {model.name} has "
            f"{model.n} ({', '.join(model.joint_names)})"
        )
    free = np.asarray(model.free_moments, dtype=float)
    return simulate_phases(
        model.chain,
        model.phases,
        model.initial_theta_rad if theta0_rad is None else theta0_rad,
        model.initial_omega_rad_s if omega0_rad_s is None else omega0_rad_s,
        MomentSchedule(schedule.breaks_s, np.ascontiguousarray(schedule.coefs * free)),
        model.duration_s if duration_s is None else duration_s,
        dt_s,
        method=method,
        stop_when_unloaded=stop_when_unloaded,
        unloaded_names=model.unloaded_names,
    )
