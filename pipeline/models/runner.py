"""Simulate a ladder model: its phases in sequence, each switch an event located in time.

    run_ladder(model, theta0_rad=None, omega0_rad_s=None, moments=None, duration_s=None, dt_s=1e-3,
               *, method="rk4") -> LadderSimulation

Fixed steps (RK4 by default; "taylor" is the thesis's scheme, Eqs 3.37–3.39 with θ̈ and a backward
difference of θ̈). After each step every event function of the phase is checked; on a sign change
the crossing is found by Brent's method on the length of a partial step from the step's start, so
the event time and state are the integrator's own (not the nearest step); the next phase starts
there and a partial step brings the run back onto the output grid. Events:

    heel_rise / trail_toe_rise   a unilateral holding moment reaches zero (the COP reaches the pivot)
    lead_foot_flat               the lead foot (rotating on its heel) reaches its flat angle
    trail_toe_off                the trailing contact's vertical force reaches zero
    left_ground                  the total (or a contact's) vertical GRF goes negative: the run
                                 stops with status "left_ground" (the chain would take off)

Numerical trouble (a singular system, a loop that cannot close, non-finite values) stops the run
with a status and message; nothing is raised after the input has been accepted. For optimisers,
`stop_when_unloaded=False` keeps the contacts bilateral (no left_ground stop).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from gaitlab.pipeline.dynamics.moment_splines import MomentSchedule
from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.models import phase_geometry
from gaitlab.pipeline.models.description import LadderModel, Phase
from gaitlab.pipeline.models.phase_dynamics import PhaseState, make_system, project_closed, solve

MAX_STEPS = 100_000  # a ladder run is Python-speed (~0.3 ms a step for Model 5): about 30 s at most


@dataclass(frozen=True)
class LadderEvent:
    name: str
    time_s: float
    phase: str


@dataclass(frozen=True)
class LadderSimulation:
    """A ladder run on the grid t_k = k·dt (the last sample is the stop time if a run ends early)."""

    model: str
    time_s: np.ndarray  # (k,)
    theta_rad: np.ndarray  # (k, n) chain angles
    omega_rad_s: np.ndarray  # (k, n)
    alpha_rad_s2: np.ndarray  # (k, n)
    joint_moments_Nm: np.ndarray  # (k, n) applied: free moments + computed holding moments
    grf_N: np.ndarray  # (k, 2) total ground reaction (x along progression, y up)
    contact_grf_N: dict  # {"lead": (k, 2), "trail": (k, 2)} for two contacts, else {}
    cop_from_pivot_m: np.ndarray  # (k,) x of the COP minus x of the pivot (NaN when not defined)
    energy_J: np.ndarray  # (k,) kinetic + potential (floor at y = 0 for the pivot)
    phase_index: np.ndarray  # (k,) index into model.phases
    events: tuple[LadderEvent, ...]
    status: str  # "ok" | "left_ground" | "loop_cannot_close" | "failed"
    message: str
    closure_error_m: float  # largest loop-closure residual after projection (0 for open chains)


def run_ladder(
    model: LadderModel,
    theta0_rad=None,
    omega0_rad_s=None,
    moments: MomentSchedule | None = None,
    duration_s: float | None = None,
    dt_s: float = 1e-3,
    *,
    method: str = "rk4",
    stop_when_unloaded: bool = True,
) -> LadderSimulation:
    """Run the model's phases in sequence (see the module docstring). `stop_when_unloaded=False`
    keeps the contacts bilateral (no left_ground / early trail_toe_off stop): for optimisers that
    penalise negative contact forces smoothly instead."""
    theta0 = _vector(model, model.initial_theta_rad if theta0_rad is None else theta0_rad, "theta0")
    omega0 = _vector(model, model.initial_omega_rad_s if omega0_rad_s is None else omega0_rad_s, "omega0")
    duration = model.duration_s if duration_s is None else float(duration_s)
    if not (np.isfinite(duration) and duration > 0):
        raise GaitlabError(f"duration_s must be a positive number (got {duration_s})")
    if not (np.isfinite(dt_s) and 0 < dt_s <= duration):
        raise GaitlabError(f"dt_s must be > 0 and no longer than duration_s (got {dt_s})")
    if duration / dt_s > MAX_STEPS:
        raise GaitlabError(
            f"{duration / dt_s:.0f} steps is too many for a ladder run (at most {MAX_STEPS}); "
            "use a larger dt_s or a shorter duration_s"
        )
    if method not in ("rk4", "taylor"):
        raise GaitlabError(f"method must be 'rk4' or 'taylor' (got {method!r})")
    schedule = moments if moments is not None else MomentSchedule.zeros(model.n)
    if schedule.n_joints != model.n:
        raise GaitlabError(
            f"moments: {schedule.n_joints} joints given, model {model.name} has "
            f"{model.n} ({', '.join(model.joint_names)})"
        )
    return _Run(model, schedule, dt_s, method, stop_when_unloaded).run(theta0, omega0, duration)


def _vector(model: LadderModel, values, name: str) -> np.ndarray:
    array = np.asarray(values, dtype=float).reshape(-1)
    if array.shape[0] != model.n:
        raise GaitlabError(
            f"{name}: {model.name} needs {model.n} values "
            f"({', '.join(model.segment_names)}), got {array.shape[0]}"
        )
    if not np.all(np.isfinite(array)):
        raise GaitlabError(f"{name}: values must be finite numbers (found NaN/inf)")
    return array


class _LoopOpen(Exception):
    """The closure projection did not converge: reported as status "loop_cannot_close"."""


class _Run:
    """The mutable per-run data (model/data split): current phase, its geometry and the records."""

    def __init__(
        self,
        model: LadderModel,
        schedule: MomentSchedule,
        dt_s: float,
        method: str,
        stop_when_unloaded: bool = True,
    ):
        self.model, self.schedule, self.dt, self.method = model, schedule, dt_s, method
        self.stop_when_unloaded = stop_when_unloaded
        self.free = np.array(model.free_moments, dtype=bool)
        self.events: list[LadderEvent] = []
        self.rows: list[tuple] = []
        self.closure_error = 0.0
        self.alpha_prev: np.ndarray | None = None

    # -- phases -------------------------------------------------------------------------------
    def enter(self, k: int, t: float, theta: np.ndarray, omega: np.ndarray):
        phase: Phase = self.model.phases[k]
        self.k, self.phase = k, phase
        holds = [(h.segment, h.joint) for h in phase.holds]
        self.system = make_system(self.model.chain, phase.segments, holds, self.free, phase.closed)
        theta, omega = phase_geometry.enter_phase(self.model, phase, theta, omega)
        self.geometry = phase_geometry.PhaseGeometry.at_start(self.model, phase, theta)
        if phase.closed:
            theta, omega, _ = project_closed(
                self.system, theta, omega, self.geometry.origin_m, self.geometry.target_m
            )
        self.alpha_prev = None
        return theta, omega

    def state(self, t: float, theta: np.ndarray, omega: np.ndarray) -> PhaseState:
        return solve(self.system, theta, omega, self.schedule(t))

    def event_values(self, t, theta, omega, s: PhaseState) -> dict[str, float]:
        values = phase_geometry.event_values(self.model, self.phase, self.geometry, theta, s)
        if not self.stop_when_unloaded:
            for name in ("left_ground", "trail_toe_off"):
                if name != self.phase.end_event:
                    values.pop(name, None)
        return values

    # -- integration --------------------------------------------------------------------------
    def step(self, t, theta, omega, h, s0: PhaseState):
        if self.method == "taylor":
            a0 = s0.alpha_rad_s2
            jerk = np.zeros_like(a0) if self.alpha_prev is None else (a0 - self.alpha_prev) / self.dt
            theta1 = theta + omega * h + 0.5 * a0 * h**2 + jerk * h**3 / 6.0
            omega1 = omega + a0 * h + 0.5 * jerk * h**2
        else:

            def accel(dt_, th, om):
                return self.state(t + dt_, th, om).alpha_rad_s2

            a1 = s0.alpha_rad_s2
            a2 = accel(0.5 * h, theta + 0.5 * h * omega, omega + 0.5 * h * a1)
            w2 = omega + 0.5 * h * a1
            a3 = accel(0.5 * h, theta + 0.5 * h * w2, omega + 0.5 * h * a2)
            w3 = omega + 0.5 * h * a2
            a4 = accel(h, theta + h * w3, omega + h * a3)
            w4 = omega + h * a3
            theta1 = theta + h / 6.0 * (omega + 2 * w2 + 2 * w3 + w4)
            omega1 = omega + h / 6.0 * (a1 + 2 * a2 + 2 * a3 + a4)
        if self.phase.closed:
            theta1, omega1, residual = project_closed(
                self.system, theta1, omega1, self.geometry.origin_m, self.geometry.target_m
            )
            if not residual < 1e-9:
                raise _LoopOpen(
                    f"the closed chain cannot close at t = {t + h:.4f} s (far end "
                    f"{residual:.3g} m from its ground point): the dependent segments cannot reach it"
                )
            self.closure_error = max(self.closure_error, residual)
        return theta1, omega1

    def record(self, t, theta, omega, s: PhaseState) -> None:
        grf, contacts, cop = phase_geometry.ground_forces(self.model, self.phase, self.geometry, theta, s)
        energy = phase_geometry.energy_J(self.model, self.phase, self.geometry, theta, omega)
        self.rows.append(
            (
                t,
                theta.copy(),
                omega.copy(),
                s.alpha_rad_s2.copy(),
                s.moments_Nm.copy(),
                grf,
                contacts,
                cop,
                energy,
                self.k,
            )
        )

    def advance(self, t, theta, omega, h):
        """One (partial) step of length h with event handling; returns (t, θ, θ̇, stop reason|None)."""
        while h > 1e-15:
            s0 = self.state(t, theta, omega)
            g0 = self.event_values(t, theta, omega, s0)
            theta1, omega1 = self.step(t, theta, omega, h, s0)
            if not (np.all(np.isfinite(theta1)) and np.all(np.isfinite(omega1))):
                return t, theta, omega, "failed: the state became non-finite"
            g1 = self.event_values(t + h, theta1, omega1, self.state(t + h, theta1, omega1))
            crossed = [name for name in g0 if g0[name] > 0.0 >= g1[name]]
            if not crossed:
                self.alpha_prev = s0.alpha_rad_s2
                return t + h, theta1, omega1, None
            tau, name = min((self.locate(t, theta, omega, h, s0, n), n) for n in crossed)
            theta, omega = self.step(t, theta, omega, tau, s0)
            t, h = t + tau, h - tau
            stop = self.fire(name, t, theta, omega)
            if stop:
                return t, theta, omega, stop
            theta, omega = self.enter(self.k + 1, t, theta, omega)
            self.alpha_prev = None
        return t, theta, omega, None

    def locate(self, t, theta, omega, h, s0, name) -> float:
        def g(tau: float) -> float:
            th, om = self.step(t, theta, omega, tau, s0)
            return self.event_values(t + tau, th, om, self.state(t + tau, th, om))[name]

        return brentq(g, 0.0, h, xtol=1e-13, rtol=1e-12) if g(0.0) > 0.0 else 0.0

    def fire(self, name: str, t, theta, omega) -> str | None:
        """Record the event; None = go on in the next phase, else why the run stops."""
        self.events.append(LadderEvent(name, float(t), self.phase.name))
        if name == "left_ground":
            return "left_ground"
        if name == self.phase.end_event and self.k + 1 < len(self.model.phases):
            return None
        return "end"

    def run(self, theta, omega, duration: float) -> LadderSimulation:
        theta, omega = self.enter(0, 0.0, theta, omega)
        start = self.event_values(0.0, theta, omega, self.state(0.0, theta, omega))
        status, message, t = "ok", "", 0.0
        n_steps = int(np.ceil(duration / self.dt - 1e-9))  # the last step ends exactly at duration
        if start.get(self.phase.end_event, 1.0) <= 0.0 and len(self.model.phases) > 1:
            self.fire(self.phase.end_event, 0.0, theta, omega)  # already due at t = 0
            theta, omega = self.enter(1, 0.0, theta, omega)
            start = self.event_values(0.0, theta, omega, self.state(0.0, theta, omega))
        self.record(0.0, theta, omega, self.state(0.0, theta, omega))
        for name in ("left_ground", "trail_toe_off"):
            if start.get(name, 1.0) <= 0.0 and name != self.phase.end_event:  # unloaded at t = 0
                self.fire(name, 0.0, theta, omega)
                return self._result(*_stop_status("left_ground" if name == "left_ground" else "end", 0.0))
        for i in range(n_steps):
            h = duration - t if i == n_steps - 1 else self.dt
            try:
                t, theta, omega, stop = self.advance(t, theta, omega, h)
            except _LoopOpen as error:
                status, message = "loop_cannot_close", str(error)
                break
            except GaitlabError as error:
                status, message = "failed", str(error)
                break
            self.record(t, theta, omega, self.state(t, theta, omega))
            if stop:
                status, message = _stop_status(stop, t)
                break
        if status == "ok" and not message:
            message = f"completed to t = {t:.6g} s ({self.method}, steps of {self.dt * 1e3:g} ms)"
        return self._result(status, message)

    def _result(self, status: str, message: str) -> LadderSimulation:
        cols = list(zip(*self.rows))
        contact_names = sorted(cols[6][0]) if cols[6][0] else []
        contacts = {c: np.array([row[c] for row in cols[6]]) for c in contact_names}
        return LadderSimulation(
            model=self.model.name,
            time_s=np.array(cols[0]),
            theta_rad=np.array(cols[1]),
            omega_rad_s=np.array(cols[2]),
            alpha_rad_s2=np.array(cols[3]),
            joint_moments_Nm=np.array(cols[4]),
            grf_N=np.array(cols[5]),
            contact_grf_N=contacts,
            cop_from_pivot_m=np.array(cols[7], dtype=float),
            energy_J=np.array(cols[8]),
            phase_index=np.array(cols[9]),
            events=tuple(self.events),
            status=status,
            message=message,
            closure_error_m=self.closure_error,
        )


def _stop_status(stop: str, t: float) -> tuple[str, str]:
    if stop == "left_ground":
        return (
            "left_ground",
            f"the vertical ground reaction reached zero at t = {t:.4f} s: the chain leaves the ground",
        )
    if stop == "end":
        return "ok", f"the run ended at its event at t = {t:.4f} s (see events)"
    return "failed", stop
