"""`gaitlab.simulate.v1` (input) and `gaitlab.simulation.v1` (output) documents (contracts.md).

    parse_spec(data: dict) -> SimulateSpec          validated input, or GaitlabError (one line)
    run_spec(spec: SimulateSpec) -> dict            runs it and returns the output document

`model` is "chain" (an open chain pinned at its first segment's distal end: the engine's
`gaitlab.pipeline.dynamics.simulation.simulate`) or a ladder name (`gaitlab.pipeline.models.LADDER`: the phases run
in sequence by `gaitlab.pipeline.models.ladder.simulate_model`, the engine's `simulate_phases`). For a ladder model every field but `schema`
and `model` is optional: segments default to the thesis's tables (or Winter's table from `height_m`
and `mass_kg`, an addition to the contract), the initial state and duration to the model's own.
Added input fields: `segment_lengths_m` {foot, tibia, femur, hat} (with height_m and mass_kg), and
`moments_preset` ("winter": Winter's net moments as nodes, "fitted": the stored
nodes of `gaitlab.pipeline.models.plausible_moments`) for a ladder model without `moments`.
Angles in the documents are degrees (the engine works in radians). The sign of `e_m` is the
thesis's (Eq. 4.2: the CM at d·u + e·(cos θ, sin θ), so Table 4.3's HAT is e_m = +0.337); the
engine's `Segment.e_m` is along its normal n(θ) = (−cos θ, −sin θ), the opposite sign, and
`engine_segment` converts (only here, at the outside). Added output fields:
`segment_names`, `joint_names`, `segment_angles_deg` (contract convention, by segment name),
`phases`, `status`, `message`, `cop_from_pivot_m`.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import replace
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from gaitlab.pipeline.dynamics.chain_model import Chain, Segment
from gaitlab.pipeline.dynamics.moment_splines import MomentSchedule
from gaitlab.pipeline.dynamics.simulation import Simulation, simulate
from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.models import LADDER
from gaitlab.pipeline.models.description import LadderModel
from gaitlab.pipeline.models.ladder import build, simulate_model
from gaitlab.pipeline.models.plausible_moments import plausible_moment_nodes
from gaitlab.pipeline.models.reference_moments import reference_moment_nodes

INPUT_SCHEMA = "gaitlab.simulate.v1"
OUTPUT_SCHEMA = "gaitlab.simulation.v1"
_STRICT = ConfigDict(extra="forbid", allow_inf_nan=False)


class SegmentIn(BaseModel):
    """One segment; `e_m` in the thesis's sign (CM at d_m·u + e_m·(cos θ, sin θ), Eq. 4.2)."""

    model_config = _STRICT
    name: str = Field(min_length=1)
    m_kg: float = Field(ge=0)
    d_m: float
    e_m: float = 0.0
    l_m: float = Field(ge=0)
    I_kgm2: float = Field(ge=0)


class MomentsIn(BaseModel):
    model_config = _STRICT
    times_s: list[float] = Field(min_length=2)
    nodes_Nm: list[list[float]] = Field(min_length=2)

    @model_validator(mode="after")
    def _shape(self) -> MomentsIn:
        if len(self.nodes_Nm) != len(self.times_s):
            raise ValueError(
                f"nodes_Nm has {len(self.nodes_Nm)} rows but times_s has {len(self.times_s)} "
                "node times; give one row of joint moments per node time"
            )
        if len({len(row) for row in self.nodes_Nm}) != 1:
            raise ValueError("every row of nodes_Nm must have the same number of joint moments")
        if any(b <= a for a, b in itertools.pairwise(self.times_s)):
            raise ValueError("times_s must be strictly increasing")
        return self


class SimulateSpec(BaseModel):
    """`gaitlab.simulate.v1`."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, populate_by_name=True)
    schema_: Literal["gaitlab.simulate.v1"] = Field(alias="schema")
    model: str
    segments: list[SegmentIn] | None = None
    theta0_deg: list[float] | None = None
    omega0_deg_s: list[float] | None = None
    duration_s: float | None = Field(default=None, gt=0, le=60.0)
    dt_s: float = Field(default=1e-3, gt=0, le=0.1)
    moments: MomentsIn | None = None
    gravity_m_s2: float = Field(default=9.81, ge=0, le=100.0)
    method: Literal["rk4", "taylor"] = "rk4"
    moments_preset: Literal["winter", "fitted"] | None = None
    height_m: float | None = Field(default=None, gt=0)
    mass_kg: float | None = Field(default=None, gt=0)
    segment_lengths_m: dict[Literal["foot", "tibia", "femur", "hat"], float] | None = None

    @model_validator(mode="after")
    def _chain_needs_everything(self) -> SimulateSpec:
        if self.model == "chain":
            missing = [
                k
                for k in ("segments", "theta0_deg", "omega0_deg_s", "duration_s")
                if getattr(self, k) is None
            ]
            if missing:
                raise ValueError(f"model 'chain' needs {', '.join(missing)}")
            if not self.segments:
                raise ValueError("segments: give at least one segment")
        if self.moments_preset is not None and (self.moments is not None or self.model == "chain"):
            raise ValueError("moments_preset is for ladder models without explicit moments")
        if self.duration_s is not None and self.dt_s > self.duration_s:
            raise ValueError(f"dt_s ({self.dt_s}) is longer than duration_s ({self.duration_s})")
        return self


def parse_spec(data: object) -> SimulateSpec:
    """Validate a decoded JSON document; any problem becomes one GaitlabError line."""
    if not isinstance(data, dict):
        raise GaitlabError("the simulation spec must be a JSON object with schema 'gaitlab.simulate.v1'")
    try:
        return SimulateSpec.model_validate(data)
    except ValidationError as error:
        first = error.errors()[0]
        where = ".".join(str(p) for p in first["loc"]) or "spec"
        more = f" (and {error.error_count() - 1} more problems)" if error.error_count() > 1 else ""
        raise GaitlabError(f"{where}: {first['msg']}{more}") from None


def engine_segment(s: SegmentIn) -> Segment:
    """The engine's segment: its e is along n(θ) = (−cos θ, −sin θ), the thesis's (cos θ, sin θ) negated."""
    return Segment(s.name, s.m_kg, s.d_m, -s.e_m, s.l_m, s.I_kgm2)


def _segments(spec: SimulateSpec) -> list[Segment]:
    return [engine_segment(s) for s in spec.segments or []]


def _schedule(spec: SimulateSpec, n_joints: int) -> MomentSchedule | None:
    if spec.moments is None:
        return None
    width = len(spec.moments.nodes_Nm[0])
    if width != n_joints:
        raise GaitlabError(
            f"moments.nodes_Nm: each row needs {n_joints} joint moments (joint 1 = ground "
            f"pivot … joint {n_joints}), got {width}"
        )
    return MomentSchedule.from_nodes(spec.moments.times_s, spec.moments.nodes_Nm)


def _radians(values: Sequence[float] | None, n: int, name: str) -> np.ndarray | None:
    if values is None:
        return None
    if len(values) != n:
        raise GaitlabError(f"{name}: expected {n} values (one per segment), got {len(values)}")
    return np.radians(np.asarray(values, dtype=float))


def _series(array: np.ndarray, degrees: bool = False) -> list[Any]:
    values = np.degrees(array) if degrees else array
    return np.round(values, 10).tolist()


def run_spec(spec: SimulateSpec) -> dict[str, Any]:
    if spec.model == "chain":
        return _run_chain(spec)
    return _run_ladder(spec)


def _run_chain(spec: SimulateSpec) -> dict[str, Any]:
    if spec.duration_s is None:  # SimulateSpec refuses it; says so for the type checker
        raise GaitlabError("model 'chain' needs duration_s")
    chain = Chain(tuple(_segments(spec)), spec.gravity_m_s2)
    theta0 = _radians(spec.theta0_deg, chain.n, "theta0_deg")
    omega0 = _radians(spec.omega0_deg_s, chain.n, "omega0_deg_s")
    if theta0 is None or omega0 is None:  # SimulateSpec refuses it; says so for the type checker
        raise GaitlabError("model 'chain' needs theta0_deg and omega0_deg_s")
    sim = simulate(
        chain, theta0, omega0, _schedule(spec, chain.n), spec.duration_s, spec.dt_s, method=spec.method
    )
    status = "ok" if sim.ok else sim.status.value
    events = [{"name": e.name, "time_s": e.time_s, "phase": "chain"} for e in sim.events]
    return _document(
        spec.model,
        chain.names,
        tuple(f"joint_{j + 1}" for j in range(chain.n)),
        sim.time_s,
        sim.theta_rad,
        sim.theta_rad,
        sim.omega_rad_s,
        sim.alpha_rad_s2,
        sim.joint_moments_Nm,
        sim.grf_N,
        {},
        sim.energy_J,
        events,
        status,
        sim.message,
        [{"name": "chain", "start_s": 0.0, "end_s": float(sim.time_s[-1])}],
        None,
    )


def _run_ladder(spec: SimulateSpec) -> dict[str, Any]:
    if spec.model not in LADDER:
        raise GaitlabError(
            f"model: unknown model {spec.model!r}; choose 'chain' or one of {', '.join(LADDER)}"
        )
    given = {s.name: s for s in _segments(spec)} if spec.segments is not None else None
    if given is not None and tuple(given) != LADDER[spec.model].segment_names:
        raise GaitlabError(
            f"segments: model {spec.model!r} needs segments named "
            f"{', '.join(LADDER[spec.model].segment_names)} in that order"
        )
    model = build(spec.model, given, height_m=spec.height_m, mass_kg=spec.mass_kg, lengths_m=_lengths_m(spec))
    if spec.gravity_m_s2 != model.chain.gravity_m_s2:
        model = _with_gravity(model, spec.gravity_m_s2)
    schedule = _preset(spec, model) if spec.moments_preset else _schedule(spec, model.n)
    sim = simulate_model(
        model,
        _radians(spec.theta0_deg, model.n, "theta0_deg"),
        _radians(spec.omega0_deg_s, model.n, "omega0_deg_s"),
        schedule,
        spec.duration_s,
        spec.dt_s,
        method=spec.method,
    )
    events = [{"name": e.name, "time_s": e.time_s, "phase": e.phase} for e in sim.events]
    return _document(
        model.name,
        model.segment_names,
        model.joint_names,
        sim.time_s,
        sim.theta_rad,
        model.contract_angles_rad(sim.theta_rad),
        sim.omega_rad_s,
        sim.alpha_rad_s2,
        sim.joint_moments_Nm,
        sim.grf_N,
        _contact_grf(sim),
        sim.energy_J,
        events,
        "ok" if sim.ok else sim.status.value,
        sim.message,
        _phases(model, sim),
        model.cop_from_pivot_m(sim),
    )


def _contact_grf(sim: Simulation) -> dict[str, np.ndarray]:
    """{lead, trail} GRF of a run with a closed-chain phase (the engine sets both or neither), else {}."""
    if sim.grf_lead_N is None or sim.grf_trail_N is None:
        return {}
    return {"lead": sim.grf_lead_N, "trail": sim.grf_trail_N}


def _lengths_m(spec: SimulateSpec) -> dict[str, float] | None:
    """`segment_lengths_m` as the ladder builder takes it (segment name → m)."""
    return None if spec.segment_lengths_m is None else dict(spec.segment_lengths_m.items())


def _preset(spec: SimulateSpec, model: LadderModel) -> MomentSchedule:
    """Winter's net moments as nodes, or the stored fitted nodes (`gaitlab.pipeline.models.plausible_moments`)."""
    if spec.moments_preset == "winter":
        times, nodes = reference_moment_nodes(model)
    else:
        times, nodes = plausible_moment_nodes(model.name)
    return MomentSchedule.from_nodes(times, nodes)


def _with_gravity(model: LadderModel, gravity_m_s2: float) -> LadderModel:
    return replace(model, chain=Chain(model.chain.segments, gravity_m_s2))


def _phases(model: LadderModel, sim: Simulation) -> list[dict[str, Any]]:
    """Each phase that ran, from its start to the event that ended it (or the end of the run)."""
    phases, start = [], 0.0
    index = np.zeros(len(sim.time_s), dtype=int) if sim.phase_index is None else sim.phase_index
    for k in sorted(set(index.tolist())):
        ends = [e.time_s for e in sim.events if e.name == model.phases[k].end_name]
        end = ends[0] if ends else float(sim.time_s[-1])
        phases.append({"name": model.phases[k].name, "start_s": start, "end_s": end})
        start = end
    return phases


def _document(
    model: str,
    segment_names: Sequence[str],
    joint_names: Sequence[str],
    time_s: np.ndarray,
    theta: np.ndarray,
    contract_theta: np.ndarray,
    omega: np.ndarray,
    alpha: np.ndarray,
    moments: np.ndarray,
    grf: np.ndarray,
    contacts: Mapping[str, np.ndarray],
    energy: np.ndarray,
    events: list[dict[str, Any]],
    status: str,
    message: str,
    phases: list[dict[str, Any]],
    cop: np.ndarray | None,
) -> dict[str, Any]:
    grf_doc: dict[str, Any] = {"x": _series(grf[:, 0]), "y": _series(grf[:, 1])}
    for name, force in contacts.items():
        grf_doc[name] = {"x": _series(force[:, 0]), "y": _series(force[:, 1])}
    document = {
        "schema": OUTPUT_SCHEMA,
        "model": model,
        "status": status,
        "message": message,
        "segment_names": list(segment_names),
        "joint_names": list(joint_names),
        "time_s": _series(time_s),
        "theta_deg": _series(theta, True),
        "omega_deg_s": _series(omega, True),
        "alpha_deg_s2": _series(alpha, True),
        "joint_moments_Nm": _series(moments),
        "grf_N": grf_doc,
        "events": events,
        "energy_J": _series(energy),
        "phases": phases,
        "segment_angles_deg": {
            name: _series(contract_theta[:, i], True) for i, name in enumerate(segment_names)
        },
    }
    if cop is not None:
        document["cop_from_pivot_m"] = [None if not math.isfinite(v) else round(float(v), 10) for v in cop]
    return document
