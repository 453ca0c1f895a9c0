"""Forward simulation of a planar chain: `simulate(...)` → a frozen `Simulation` (thesis §3.4.2, §4.3–4.4, §5.2).

Bad input (wrong array lengths, NaN, dt ≤ 0, a closed chain that cannot close at t = 0, a held
segment that is moving) raises GaitlabError. Trouble during the run is reported, not raised: the
returned `Simulation` has a `Status` and a one-line `message`, and its arrays stop at the last good
sample (never NaNs). The whole run is one compiled call (`integrators.run_kernel`).
"""

from __future__ import annotations

import enum
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from gaitlab.pipeline.dynamics import integrators as kernels
from gaitlab.pipeline.dynamics.chain_model import Chain
from gaitlab.pipeline.dynamics.closed_chain import ClosedLoop, close_loop, make_loop
from gaitlab.pipeline.dynamics.foot_constraint import Hold, cop_offset_m, validate_holds
from gaitlab.pipeline.dynamics.moment_splines import MomentSchedule
from gaitlab.pipeline.dynamics.open_chain import chain_matrix, state_vector
from gaitlab.pipeline.errors import GaitlabError

MAX_STEPS = 5_000_000


class Status(enum.Enum):
    COMPLETED = "completed"
    STOPPED_AT_EVENT = "stopped_at_event"  # a terminal AngleEvent was reached
    LEFT_GROUND = "left_ground"  # a contact's vertical GRF fell to zero
    LOOP_CANNOT_CLOSE = "loop_cannot_close"  # the closed chain's far end is out of reach
    NUMERICAL_FAILURE = "numerical_failure"  # singular equations or non-finite accelerations


_STATUS = {
    kernels.OK: Status.COMPLETED,
    kernels.ANGLE_EVENT: Status.STOPPED_AT_EVENT,
    kernels.LEFT_GROUND: Status.LEFT_GROUND,
    kernels.LOOP_OPEN: Status.LOOP_CANNOT_CLOSE,
    kernels.NUMERICAL: Status.NUMERICAL_FAILURE,
}


@dataclass(frozen=True)
class AngleEvent:
    """End the run when segment `segment`'s angle reaches `value_rad` (direction −1 falling, +1 rising,
    0 either way from where it starts), e.g. the lead foot becoming flat (DS phase 1 → 2)."""

    name: str
    segment: int
    value_rad: float
    direction: int = 0


@dataclass(frozen=True)
class Event:
    name: str
    time_s: float
    kind: str  # "release" | "unloaded" | "angle"
    phase: str = ""  # the phase it happened in (`phases.simulate_phases`; "" for one `simulate`)


@dataclass(frozen=True)
class Simulation:
    """Samples on the grid k·dt (the last one at the stopping event if the run ended early)."""

    time_s: np.ndarray  # (k,)
    theta_rad: np.ndarray  # (k, n)
    omega_rad_s: np.ndarray  # (k, n)
    alpha_rad_s2: np.ndarray  # (k, n)
    joint_moments_Nm: np.ndarray  # (k, n) M_1 … M_n applied, incl. hold moments (M_1 = ground pivot)
    end_moment_Nm: np.ndarray  # (k,) hold moment at the far end of a closed chain (0 otherwise)
    grf_N: np.ndarray  # (k, 2) total GRF = Σ m_i (a_i + g), thesis Eqs 4.17–4.20
    grf_trail_N: np.ndarray | None  # (k, 2) closed chain: force on the far end (Lagrange multipliers)
    grf_lead_N: np.ndarray | None  # (k, 2) closed chain: total − trail (thesis §5.2.4)
    cop_m: dict[str, np.ndarray]  # hold name → (k,) COP x relative to its pivot (NaN when released)
    energy_J: np.ndarray  # (k,) kinetic + potential (y = 0 at joint 1)
    events: tuple[Event, ...]
    status: Status
    message: str
    method: str
    dt_s: float
    holds: tuple[Hold, ...] = field(default=())
    loop: ClosedLoop | None = None
    phase_index: np.ndarray | None = None  # (k,) index into phase_names (`phases.simulate_phases`)
    phase_names: tuple[str, ...] = ()

    @property
    def ok(self) -> bool:
        return self.status in (Status.COMPLETED, Status.STOPPED_AT_EVENT)


def simulate(
    chain: Chain,
    theta0_rad: ArrayLike,  # (n,)
    omega0_rad_s: ArrayLike,  # (n,)
    moments: MomentSchedule | None,
    duration_s: float,
    dt_s: float,
    *,
    method: str = "rk4",
    constraint: ClosedLoop | str | None = None,
    holds: Iterable[Hold] = (),
    events: Iterable[AngleEvent] = (),
    stop_when_unloaded: bool = True,
    start_s: float = 0.0,
    unloaded_names: tuple[str, str] | None = None,
) -> Simulation:
    """Integrate the chain from (θ0, θ̇0) at `start_s` for `duration_s` at fixed step `dt_s`.

    constraint: None (open chain pinned at joint 1), a `closed_chain.ClosedLoop`, or "closed" (far end
    pinned where θ0 puts it, the last two segments dependent). holds: `foot_constraint.Hold`s (flat
    foot, held toe, Model 2's upright HAT). events: `AngleEvent`s that end the run. The steps end on
    the grid k·dt (from t = 0, whatever `start_s`) and at `start_s + duration_s`; the moments are
    evaluated at the absolute time. unloaded_names: the names of the contact-unloaded events (lead or
    only contact, trailing contact; default "left_ground" for an open chain, else
    "lead_contact_unloaded", "trail_contact_unloaded").
    """
    theta0 = state_vector(chain, theta0_rad, "theta0_rad").copy()
    omega0 = state_vector(chain, omega0_rad_s, "omega0_rad_s").copy()
    grid = step_grid(start_s, duration_s, dt_s)
    if method not in ("rk4", "taylor"):
        raise GaitlabError(f"method {method!r} is unknown; use 'rk4' (accurate default) or 'taylor' (thesis)")
    schedule = MomentSchedule.zeros(chain.n) if moments is None else moments
    if schedule.n_joints != chain.n:
        raise GaitlabError(
            f"moments: the schedule has {schedule.n_joints} joints but the chain has "
            f"{chain.n} (joint 1 = ground pivot … joint {chain.n})"
        )
    loop = _loop(chain, theta0, constraint)
    holds = validate_holds(chain, holds)
    _check_holds(chain, holds, omega0, loop)
    if loop is not None:
        theta0, omega0 = close_loop(chain, theta0, omega0, loop)
    angle_events = _angle_events(chain, events, theta0)
    names = _unloaded_names(loop, unloaded_names)
    return _run(
        chain,
        theta0,
        omega0,
        schedule,
        grid,
        float(dt_s),
        method,
        loop,
        holds,
        angle_events,
        stop_when_unloaded,
        names,
    )


@dataclass(frozen=True)
class StepGrid:
    """Where a run's steps end: (k0 + 1)·dt, (k0 + 2)·dt, … and `end_s` (`nsteps` of them)."""

    start_s: float
    end_s: float
    k0: int
    nsteps: int


GRID_TOLERANCE = 1e-6  # of a step: a start or end this close to a grid point is on it


def step_grid(start_s: float, duration_s: float, dt_s: float) -> StepGrid:
    for name, value in (("duration_s", duration_s), ("dt_s", dt_s)):
        if not (isinstance(value, (int, float, np.floating)) and np.isfinite(value) and value > 0):
            raise GaitlabError(f"{name} must be a finite number > 0 (got {value!r})")
    if not (isinstance(start_s, (int, float, np.floating)) and np.isfinite(start_s) and start_s >= 0):
        raise GaitlabError(f"start_s must be a finite number >= 0 (got {start_s!r})")
    start, dt = float(start_s), float(dt_s)
    end = start + float(duration_s)
    k0 = int(np.floor(start / dt + GRID_TOLERANCE))
    last = int(np.floor(end / dt + GRID_TOLERANCE))  # the last grid point not after the end
    partial = end - last * dt > GRID_TOLERANCE * dt
    nsteps = last - k0 + int(partial)
    if nsteps < 1 or nsteps > MAX_STEPS:
        raise GaitlabError(f"duration_s / dt_s gives {nsteps} steps; use between 1 and {MAX_STEPS}")
    return StepGrid(start, end if partial else last * dt, k0, nsteps)


def _unloaded_names(loop: ClosedLoop | None, names: Sequence[str] | None) -> tuple[str, str]:
    if names is not None:
        if len(names) != 2 or not all(isinstance(n, str) and n for n in names):
            raise GaitlabError(f"unloaded_names: give two event names (lead, trail), got {names!r}")
        return (str(names[0]), str(names[1]))
    return (
        ("left_ground", "left_ground")
        if loop is None
        else ("lead_contact_unloaded", "trail_contact_unloaded")
    )


def _loop(chain: Chain, theta0: np.ndarray, constraint: ClosedLoop | str | None) -> ClosedLoop | None:
    if constraint is None:
        return None
    if isinstance(constraint, str):
        if constraint != "closed":
            raise GaitlabError(f"constraint {constraint!r} is unknown; use None, 'closed' or a ClosedLoop")
        return make_loop(chain, theta0)
    if isinstance(constraint, ClosedLoop):
        return make_loop(chain, theta0, constraint.end_m, constraint.dependent)
    raise GaitlabError(f"constraint: expected None, 'closed' or ClosedLoop, got {type(constraint).__name__}")


def _check_holds(chain: Chain, holds: Sequence[Hold], omega0: np.ndarray, loop: ClosedLoop | None) -> None:
    for hold in holds:
        if abs(omega0[hold.segment]) > 1e-12:
            raise GaitlabError(
                f"hold {hold.name!r}: segment {chain.names[hold.segment]!r} is held still, "
                f"so its initial angular velocity must be 0 (got {omega0[hold.segment]})"
            )
        if loop is not None and hold.segment in loop.dependent:
            raise GaitlabError(
                f"hold {hold.name!r}: segment {chain.names[hold.segment]!r} is one of the "
                "loop's dependent segments; hold another or choose other dependents"
            )
        if loop is None and hold.joint == chain.n:
            raise GaitlabError(f"hold {hold.name!r}: the far end (joint {chain.n}) is free in an open chain")


def _angle_events(chain: Chain, events: Iterable[AngleEvent], theta0: np.ndarray) -> tuple[AngleEvent, ...]:
    events = tuple(events)
    for event in events:
        if (
            not isinstance(event, AngleEvent)
            or not 0 <= event.segment < chain.n
            or not np.isfinite(event.value_rad)
            or event.direction not in (-1, 0, 1)
        ):
            raise GaitlabError(
                f"events: each must be an AngleEvent on a segment 0..{chain.n - 1} with a "
                f"finite value and direction -1/0/+1; got {event!r}"
            )
    return events


def _angle_arrays(events: Sequence[AngleEvent], theta0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    index = np.array([e.segment for e in events], dtype=np.int64)
    table = np.zeros((len(events), 2))
    for row, event in enumerate(events):
        start = theta0[event.segment] - event.value_rad
        sign = {-1: 1.0, 1: -1.0}.get(event.direction, 1.0 if start >= 0 else -1.0)
        table[row] = (event.value_rad, sign)
    return index, table


def kernel_inputs(
    chain: Chain, loop: ClosedLoop | None, holds: Sequence[Hold], stop_when_unloaded: bool, grid: StepGrid
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The packed arrays `integrators.run_kernel` takes: P (5, n), cfg_i, cfg_f, hold_i, hold_f."""
    P = chain_matrix(chain)
    closed = loop is not None
    dep, end, branch = (
        ((0, 0), (0.0, 0.0), 1.0) if loop is None else (loop.dependent, loop.end_m, loop.branch)
    )
    cfg_i = np.array([int(closed), dep[0], dep[1], int(stop_when_unloaded), grid.k0], dtype=np.int64)
    cfg_f = np.array(
        [
            chain.gravity_m_s2,
            end[0],
            end[1],
            branch,
            float(np.sum(P[0])),
            grid.start_s,
            grid.end_s,
        ]
    )
    hold_i = np.array([[h.segment, h.joint, int(h.release_at_pivot)] for h in holds], dtype=np.int64).reshape(
        len(holds), 3
    )
    hold_f = np.array([h.contact_side for h in holds], dtype=np.float64)
    return P, cfg_i, cfg_f, hold_i, hold_f


def _run(
    chain: Chain,
    theta0: np.ndarray,
    omega0: np.ndarray,
    schedule: MomentSchedule,
    grid: StepGrid,
    dt: float,
    method: str,
    loop: ClosedLoop | None,
    holds: tuple[Hold, ...],
    angle_events: tuple[AngleEvent, ...],
    stop_unloaded: bool,
    names: tuple[str, str],
) -> Simulation:
    P, cfg_i, cfg_f, hold_i, hold_f = kernel_inputs(chain, loop, holds, stop_unloaded, grid)
    nsteps = grid.nsteps
    ang_i, ang_f = _angle_arrays(angle_events, theta0)
    columns = kernels.output_columns(chain.n, len(holds))
    out = np.empty((nsteps + 2, columns["mu"].stop))
    nh = len(holds)
    ev_time, ev_kind, ev_index = (
        np.empty(nh + 4),
        np.empty(nh + 4, dtype=np.int64),
        np.empty(nh + 4, dtype=np.int64),
    )
    code, k, n_ev = kernels.run_kernel(
        P,
        cfg_i,
        cfg_f,
        schedule.breaks_s,
        schedule.coefs,
        hold_i,
        hold_f,
        np.ones(nh, dtype=np.int64),
        ang_i,
        ang_f,
        theta0,
        omega0,
        dt,
        nsteps,
        kernels.TAYLOR if method == "taylor" else kernels.RK4,
        out,
        ev_time,
        ev_kind,
        ev_index,
    )
    events = tuple(
        _event(ev_kind[i], ev_index[i], ev_time[i], holds, angle_events, names) for i in range(n_ev)
    )
    return _assemble(chain, out[:k], columns, _STATUS[code], events, method, dt, holds, loop, nsteps)


def _event(
    kind: int,
    index: int,
    time_s: float,
    holds: Sequence[Hold],
    angle_events: Sequence[AngleEvent],
    names: Sequence[str],
) -> Event:
    if kind == kernels.EV_RELEASE:
        return Event(holds[index].name, float(time_s), "release")
    if kind == kernels.EV_ANGLE:
        return Event(angle_events[index].name, float(time_s), "angle")
    return Event(names[index], float(time_s), "unloaded")


def _assemble(
    chain: Chain,
    out: np.ndarray,
    columns: dict[str, slice],
    status: Status,
    events: tuple[Event, ...],
    method: str,
    dt: float,
    holds: tuple[Hold, ...],
    loop: ClosedLoop | None,
    nsteps: int,
) -> Simulation:
    time, theta, omega, alpha, moments, end_moment, lam, grf, energy, mu = (
        out[:, columns[name]]
        for name in (
            "time_s",
            "theta",
            "omega",
            "alpha",
            "moments",
            "end_moment",
            "lam",
            "grf",
            "energy",
            "mu",
        )
    )
    time, end_moment, energy = time[:, 0], end_moment[:, 0], energy[:, 0]
    trail = lam.copy() if loop is not None else None
    lead = grf - lam if loop is not None else None
    cop = {}
    for h, hold in enumerate(holds):
        if hold.joint in (0, chain.n):
            if hold.joint == 0:
                force_y = grf[:, 1] if lead is None else lead[:, 1]
            else:
                assert trail is not None, "a hold at the far end needs the closed loop (_check_holds)"
                force_y = trail[:, 1]
            offset = cop_offset_m(hold.ground_moment_Nm(mu[:, h], chain.n), force_y)
            released = [e.time_s for e in events if e.kind == "release" and e.name == hold.name]
            if released:
                offset = np.where(time > released[0] + 1e-12, np.nan, offset)
            cop[hold.name] = offset
    return Simulation(
        time.copy(),
        theta.copy(),
        omega.copy(),
        alpha.copy(),
        moments.copy(),
        end_moment.copy(),
        grf.copy(),
        trail,
        lead,
        cop,
        energy.copy(),
        events,
        status,
        status_message(status, time, events, nsteps, dt, method),
        method,
        dt,
        holds,
        loop,
    )


def status_message(
    status: Status, time: np.ndarray, events: Sequence[Event], nsteps: int, dt: float, method: str
) -> str:
    last = float(time[-1]) if time.shape[0] else 0.0
    if status is Status.COMPLETED:
        return f"completed {nsteps} steps of {dt * 1e3:g} ms ({method}) to t = {last:.6g} s"
    if status is Status.STOPPED_AT_EVENT:
        return f"stopped at event {events[-1].name!r} at t = {events[-1].time_s:.9g} s"
    if status is Status.LEFT_GROUND:
        return (
            f"{events[-1].name} at t = {events[-1].time_s:.9g} s: the vertical ground reaction fell to "
            "zero, so the chain would leave the ground; results end there"
        )
    if status is Status.LOOP_CANNOT_CLOSE:
        return (
            f"the closed chain cannot close after t = {last:.6g} s: the far end moved out of reach of "
            "the dependent segments (or they became fully stretched); results end there"
        )
    return (
        f"numerical failure after t = {last:.6g} s: singular equations of motion or non-finite "
        "accelerations (a massless free segment, or a time step too large); results end there"
    )
