"""A run in phases: one chain whose holds and closure change at events (thesis §4.4.2, §5.3).

    Phase(name, holds=(), closed=False, dependent=None, end=None)
    simulate_phases(chain, phases, theta0_rad, omega0_rad_s, moments, duration_s, dt_s, *,
                    method="rk4", stop_when_unloaded=True, unloaded_names=None) -> Simulation

Every phase is the whole chain (a segment that does not move in a phase is held, so the equations,
the GRF Σ m (a + g) and the energy are the whole body's in every phase). A phase ends at its `end`:
- the name of one of its holds, released when the COP reaches its pivot (heel rise, toe rise): the
  engine goes on in the same compiled call, so the next phase must be this one without that hold;
- an `AngleEvent` (the lead foot reaching flat, DS 1 → 2): the call stops there; the segments the
  next phase holds stop in a plastic impact (`closed_chain.impact_velocities`), the segment that
  reached its angle is set to it exactly, and the next call goes on from that instant, on the same
  time grid (its first sample is the state after the impact; the one before it is dropped);
- the name of a contact's unloaded event (the trailing toe off, DS 3): the run ends there with
  status STOPPED_AT_EVENT (an unloaded contact in another phase ends it with LEFT_GROUND);
- None: the phase runs to the end.

The result is one `Simulation` (the samples of all calls) with `phase_index` and `phase_names`, and
each event's `phase`.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike

from gaitlab.pipeline.dynamics.chain_model import Chain
from gaitlab.pipeline.dynamics.closed_chain import impact_velocities, make_loop
from gaitlab.pipeline.dynamics.foot_constraint import Hold
from gaitlab.pipeline.dynamics.moment_splines import MomentSchedule
from gaitlab.pipeline.dynamics.open_chain import state_vector
from gaitlab.pipeline.dynamics.simulation import (
    GRID_TOLERANCE,
    AngleEvent,
    Event,
    Simulation,
    Status,
    simulate,
    status_message,
)
from gaitlab.pipeline.errors import GaitlabError


@dataclass(frozen=True)
class Phase:
    """One stretch of a run with fixed holds and closure, and what ends it (module docstring)."""

    name: str
    holds: tuple[Hold, ...] = ()
    closed: bool = False  # the far end pinned where the phase sequence's first closed phase put it
    dependent: tuple[int, int] | None = None  # closed: the segments solved from the closure
    end: AngleEvent | str | None = None

    @property
    def end_name(self) -> str | None:
        return self.end.name if isinstance(self.end, AngleEvent) else self.end

    def releases_into(self, following: Phase) -> bool:
        """Whether this phase ends by releasing one of its holds and `following` is the same phase
        without that hold (so one engine call runs both)."""
        released = [h for h in self.holds if h.name == self.end]
        return (
            bool(released)
            and following.holds == tuple(h for h in self.holds if h.name != self.end)
            and (following.closed, following.dependent) == (self.closed, self.dependent)
        )


def check_phases(chain: Chain, phases: Iterable[Phase]) -> tuple[Phase, ...]:
    phases = tuple(phases)
    if not phases or not all(isinstance(p, Phase) for p in phases):
        raise GaitlabError("phases: give one or more dynamics.phases.Phase")
    for k, phase in enumerate(phases):
        is_hold = isinstance(phase.end, str) and phase.end in [h.name for h in phase.holds]
        if is_hold and (k + 1 == len(phases) or not phase.releases_into(phases[k + 1])):
            raise GaitlabError(
                f"phase {phase.name!r} ends when hold {phase.end!r} is released, so the next phase "
                "must be the same phase without that hold"
            )
        if isinstance(phase.end, AngleEvent) and not 0 <= phase.end.segment < chain.n:
            raise GaitlabError(f"phase {phase.name!r}: its end angle is on segment {phase.end.segment}")
    return phases


@dataclass
class _Pieces:
    """The calls' samples, appended as they come."""

    sims: list[Simulation]
    index: list[np.ndarray]  # (k,) phase index per sample of each call
    events: list[Event]


def simulate_phases(
    chain: Chain,
    phases: Iterable[Phase],
    theta0_rad: ArrayLike,
    omega0_rad_s: ArrayLike,
    moments: MomentSchedule | None,
    duration_s: float,
    dt_s: float,
    *,
    method: str = "rk4",
    stop_when_unloaded: bool = True,
    unloaded_names: tuple[str, str] | None = None,
) -> Simulation:
    """Run `phases` in sequence from (θ0, θ̇0) at t = 0 for `duration_s` (module docstring)."""
    phases = check_phases(chain, phases)
    theta = state_vector(chain, theta0_rad, "theta0_rad").copy()
    omega = state_vector(chain, omega0_rad_s, "omega0_rad_s").copy()
    end_s, t, k = float(duration_s), 0.0, 0
    pieces = _Pieces([], [], [])
    end_m = None
    while True:
        last = k
        while last + 1 < len(phases) and phases[last].releases_into(phases[last + 1]):
            last += 1  # these phases run in one call, switching at hold releases
        final = phases[last]
        angle = (final.end,) if isinstance(final.end, AngleEvent) else ()
        if angle and _reached(angle[0], theta):  # already there: the phase is empty
            pieces.events.append(Event(angle[0].name, t, "angle", final.name))
            if last + 1 == len(phases):
                return _joined(chain, phases, pieces, Status.STOPPED_AT_EVENT, method, dt_s)
            theta, omega = _enter(chain, angle[0], phases[last + 1], theta, omega)
            k = last + 1
            continue
        loop = make_loop(chain, theta, end_m, phases[k].dependent) if phases[k].closed else None
        sim = simulate(
            chain,
            theta,
            omega,
            moments,
            end_s - t,
            dt_s,
            method=method,
            constraint=loop,
            holds=phases[k].holds,
            events=angle,
            stop_when_unloaded=stop_when_unloaded,
            start_s=t,
            unloaded_names=unloaded_names,
        )
        end_m = sim.loop.end_m if sim.loop is not None else None
        k = _add(pieces, phases, k, sim)
        status = sim.status
        if status is Status.LEFT_GROUND and pieces.events[-1].name == phases[k].end_name:
            status = Status.STOPPED_AT_EVENT  # the unloaded contact is this phase's end
        if status is not Status.STOPPED_AT_EVENT or not angle or last + 1 == len(phases):
            return _joined(chain, phases, pieces, status, method, dt_s)
        t, k = float(sim.time_s[-1]), last + 1  # the angle ends `final` (phases it skipped: empty)
        theta, omega = _enter(chain, angle[0], phases[k], sim.theta_rad[-1], sim.omega_rad_s[-1])
        if end_s - t <= GRID_TOLERANCE * dt_s:
            return _joined(chain, phases, pieces, status, method, dt_s)


def _reached(event: AngleEvent, theta: np.ndarray) -> bool:
    """The angle is at or past its value in the event's direction (direction 0: never at the start)."""
    value = theta[event.segment] - event.value_rad
    return (event.direction == -1 and value <= 0) or (event.direction == 1 and value >= 0)


def _enter(
    chain: Chain, event: AngleEvent, phase: Phase, theta: ArrayLike, omega: ArrayLike
) -> tuple[np.ndarray, np.ndarray]:
    """The state that starts `phase` after `event`: the segment that reached its angle is put on it
    if the phase holds it, and the velocities take the plastic impact onto the phase's holds."""
    theta, omega = np.array(theta, dtype=float), np.array(omega, dtype=float)
    held = tuple(h.segment for h in phase.holds)
    if event.segment in held:
        theta[event.segment] = event.value_rad
    omega = impact_velocities(chain, theta, omega, held, phase.closed)
    omega[list(held)] = 0.0  # exactly (the projection leaves them at rounding level)
    return theta, omega


def _add(pieces: _Pieces, phases: tuple[Phase, ...], k: int, sim: Simulation) -> int:
    """Append one call's samples and events (the previous call's last sample, the state before the
    impact at the same instant, is dropped); returns the phase the call ended in."""
    if pieces.sims:
        previous = pieces.sims[-1]
        pieces.sims[-1] = _head(previous, len(previous.time_s) - 1)
        pieces.index[-1] = pieces.index[-1][:-1]
    index = np.full(len(sim.time_s), k, dtype=np.int64)
    for event in sim.events:
        name = phases[k].name
        if event.kind == "release" and event.name == phases[k].end and k + 1 < len(phases):
            index[sim.time_s >= event.time_s] = k + 1
            k += 1
        pieces.events.append(replace(event, phase=name))
    pieces.sims.append(sim)
    pieces.index.append(index)
    return k


def _head(sim: Simulation, k: int) -> Simulation:
    cut = {
        name: getattr(sim, name)[:k]
        for name in (
            "time_s",
            "theta_rad",
            "omega_rad_s",
            "alpha_rad_s2",
            "joint_moments_Nm",
            "end_moment_Nm",
            "grf_N",
            "energy_J",
        )
    }
    trail = None if sim.grf_trail_N is None else sim.grf_trail_N[:k]
    lead = None if sim.grf_lead_N is None else sim.grf_lead_N[:k]
    cop = {name: values[:k] for name, values in sim.cop_m.items()}
    return replace(sim, grf_trail_N=trail, grf_lead_N=lead, cop_m=cop, **cut)


def _joined(
    chain: Chain, phases: tuple[Phase, ...], pieces: _Pieces, status: Status, method: str, dt_s: float
) -> Simulation:
    sims = pieces.sims
    if not sims:  # every phase was empty at t = 0 (an angle already reached): nothing ran
        raise GaitlabError("phases: every phase's end angle is already reached at the start")

    def stack(name: str) -> np.ndarray:
        return np.concatenate([getattr(s, name) for s in sims])

    closed = any(s.grf_trail_N is not None for s in sims)
    trail = lead = None
    if closed:
        trail = np.concatenate(
            [np.zeros_like(s.grf_N) if s.grf_trail_N is None else s.grf_trail_N for s in sims]
        )
        lead = np.concatenate([s.grf_N if s.grf_lead_N is None else s.grf_lead_N for s in sims])
    names = sorted({name for s in sims for name in s.cop_m})
    cop = {
        name: np.concatenate([s.cop_m.get(name, np.full(len(s.time_s), np.nan)) for s in sims])
        for name in names
    }
    holds = tuple(dict.fromkeys(h for p in phases for h in p.holds))
    time = stack("time_s")
    events = tuple(pieces.events)
    nsteps = int(round(float(time[-1]) / dt_s))
    return Simulation(
        time,
        stack("theta_rad"),
        stack("omega_rad_s"),
        stack("alpha_rad_s2"),
        stack("joint_moments_Nm"),
        stack("end_moment_Nm"),
        stack("grf_N"),
        trail,
        lead,
        cop,
        stack("energy_J"),
        events,
        status,
        status_message(status, time, events, nsteps, dt_s, method),
        method,
        dt_s,
        holds,
        sims[-1].loop,
        np.concatenate(pieces.index),
        tuple(p.name for p in phases),
    )
