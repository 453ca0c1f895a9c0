"""Thesis Chapter 3 reproduced: Models 1 and 2 at Winter's slow, natural and fast walking (Table 3.2).

For each speed the leg swings through an arc 2θ0 symmetric about the vertical, θ0 = asin(s / 2l1)
for the step length s (§3.5), and the initial angular velocity is found by root finding (Brent) so
that the leg reaches −θ0 after one step, 60/cadence s. The runs themselves are the engine's RK4 at
1 ms (`gaitlab.pipeline.models.ladder.simulate_model`). Outputs per run: hip velocity, GRF, and the GRF's gravitational ("structural
support", §3.7), centripetal and muscular parts (§3.4.3, Eqs 3.46–3.49, 3.56–3.61: each source's
share of C in B θ̈ = C gives its share of θ̈, and that share's CM accelerations its share of the GRF;
the gravitational part also carries m·g).

    python -m gaitlab.pipeline.thesis.chapter3        prints the comparison with thesis Table 3.3 (markdown)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from gaitlab.pipeline.dynamics import chain_kinematics as kin
from gaitlab.pipeline.dynamics.closed_chain import constrained_dynamics
from gaitlab.pipeline.dynamics.open_chain import bias, mass_matrix
from gaitlab.pipeline.dynamics.simulation import Simulation
from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.models.description import LadderModel
from gaitlab.pipeline.models.ladder import build, simulate_model

# Table 3.2: step length (m) and cadence (steps/min)
SPEEDS = {"slow": (0.69, 87.0), "natural": (0.75, 105.0), "fast": (0.82, 123.0)}
# Table 3.3 (thesis): RMS of Model 1 − Model 2, velocity (m/s) and GRF (% BW), (x, y)
THESIS_TABLE_3_3 = {
    "velocity_m_s": {"slow": (0.03, 0.01), "natural": (0.03, 0.01), "fast": (0.02, 0.01)},
    "grf_percent_bw": {"slow": (3.18, 1.50), "natural": (3.16, 1.61), "fast": (2.83, 1.57)},
    "gravitational_percent_bw": {"slow": (0.38, 1.60), "natural": (0.45, 1.86), "fast": (0.62, 2.16)},
    "centripetal_percent_bw": {"slow": (0.26, 0.90), "natural": (0.36, 1.14), "fast": (0.52, 1.50)},
}


@dataclass(frozen=True)
class StepRun:
    """One model at one speed: the run and its Chapter 3 outputs on the run's time grid."""

    model: str
    speed: str
    theta0_rad: float
    omega0_rad_s: float
    step_s: float
    simulation: Simulation
    hip_velocity_m_s: np.ndarray  # (k, 2)
    grf_percent_bw: np.ndarray  # (k, 2)
    components_percent_bw: dict  # {"gravitational"|"centripetal"|"muscular": (k, 2)}
    body_weight_N: float


class _Arrival:
    """solve_ivp's event: the leg reaching −θ0 (θ_1 + θ0 falling through 0) ends the run."""

    terminal = True
    direction = -1

    def __init__(self, theta0: float) -> None:
        self.theta0 = theta0

    def __call__(self, t: float, y: np.ndarray) -> float:
        return y[0] + self.theta0


def arrival_time_s(model: LadderModel, theta0: float, omega0: float, limit_s: float = 5.0) -> float:
    """Time for the leg to swing from θ0 to −θ0 (accurate adaptive integration; inf if it never does)."""
    holds = model.phases[0].holds
    n = model.n
    zero = np.zeros(n)

    def rhs(t, y):
        alpha, _, _ = constrained_dynamics(model.chain, y[:n], y[n:], zero, closed=False, holds=holds)
        return np.concatenate([y[n:], alpha])

    y0 = np.zeros(2 * n)
    y0[0], y0[n] = theta0, omega0
    result = solve_ivp(
        rhs, (0.0, limit_s), y0, method="DOP853", rtol=1e-10, atol=1e-11, events=_Arrival(theta0)
    )
    return float(result.t_events[0][0]) if result.t_events[0].size else math.inf


def initial_velocity_for_cadence(model: LadderModel, theta0: float, step_s: float) -> float:
    """ω0 < 0 such that the leg reaches −θ0 after `step_s` (Brent's method on the arrival time)."""

    def excess(omega0: float) -> float:
        return min(arrival_time_s(model, theta0, omega0), 10.0) - step_s

    low, high = -0.2, -8.0
    while excess(low) < 0:  # even a slow start arrives in time: start slower still
        low /= 2.0
        if abs(low) < 1e-4:
            raise GaitlabError("no initial velocity is slow enough for this cadence")
    if excess(high) > 0:
        raise GaitlabError(f"no initial velocity reaches the cadence (step {step_s:.3f} s)")
    return brentq(excess, low, high, xtol=1e-10, rtol=1e-10)


def grf_components_N(model: LadderModel, sim: Simulation) -> dict[str, np.ndarray]:
    """Split the GRF (k, 2) into gravitational, centripetal and muscular parts (§3.4.3)."""
    chain = model.chain
    total_mass = float(np.sum(chain.arrays().m_kg))
    zero = np.zeros(chain.n)
    parts = {
        name: np.zeros((sim.time_s.shape[0], 2)) for name in ("gravitational", "centripetal", "muscular")
    }
    for k, (theta, omega, moments) in enumerate(
        zip(sim.theta_rad, sim.omega_rad_s, sim.joint_moments_Nm, strict=True)
    ):
        B = mass_matrix(chain, theta)
        c_g = bias(chain, theta, zero, zero)
        c_c = bias(chain, theta, omega, zero) - c_g
        c_m = bias(chain, theta, zero, moments) - c_g
        parts["gravitational"][k] = (
            kin.cm_accelerations_m_s2(chain, theta, zero, np.linalg.solve(B, c_g))[0].T @ chain.arrays().m_kg
        )
        parts["gravitational"][k, 1] += total_mass * chain.gravity_m_s2
        parts["centripetal"][k] = (
            kin.cm_accelerations_m_s2(chain, theta, omega, np.linalg.solve(B, c_c))[0].T @ chain.arrays().m_kg
        )
        parts["muscular"][k] = (
            kin.cm_accelerations_m_s2(chain, theta, zero, np.linalg.solve(B, c_m))[0].T @ chain.arrays().m_kg
        )
    return parts


def run_step(name: str, speed: str, dt_s: float = 1e-3) -> StepRun:
    """Model `name` ("model1" | "model2") at a Table 3.2 speed, ω0 from root finding."""
    model = build(name)
    step_length_m, cadence = SPEEDS[speed]
    leg_length = model.chain.segments[0].l_m
    theta0 = math.asin(step_length_m / (2.0 * leg_length))
    step_s = 60.0 / cadence
    omega0 = initial_velocity_for_cadence(model, theta0, step_s)
    theta_start = np.zeros(model.n)
    omega_start = np.zeros(model.n)
    theta_start[0], omega_start[0] = theta0, omega0
    sim = simulate_model(model, theta_start, omega_start, None, step_s, dt_s)
    body_weight = float(np.sum(model.chain.arrays().m_kg)) * model.chain.gravity_m_s2
    l1 = model.chain.segments[0].l_m
    th, om = sim.theta_rad[:, 0], sim.omega_rad_s[:, 0]
    hip_velocity = np.stack([-l1 * np.cos(th) * om, -l1 * np.sin(th) * om], axis=1)
    parts = {k: 100.0 * v / body_weight for k, v in grf_components_N(model, sim).items()}
    return StepRun(
        name,
        speed,
        theta0,
        omega0,
        step_s,
        sim,
        hip_velocity,
        100.0 * sim.grf_N / body_weight,
        parts,
        body_weight,
    )


def _rms(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    n = min(a.shape[0], b.shape[0])
    diff = a[:n] - b[:n]
    x, y = np.sqrt(np.mean(diff**2, axis=0))
    return float(x), float(y)


def table_3_3(dt_s: float = 1e-3) -> dict:
    """Ours: RMS of Model 1 − Model 2 per speed, the same rows as thesis Table 3.3, and the runs."""
    rows: dict = {key: {} for key in THESIS_TABLE_3_3}
    runs = {}
    for speed in SPEEDS:
        one, two = run_step("model1", speed, dt_s), run_step("model2", speed, dt_s)
        runs[speed] = (one, two)
        rows["velocity_m_s"][speed] = _rms(one.hip_velocity_m_s, two.hip_velocity_m_s)
        rows["grf_percent_bw"][speed] = _rms(one.grf_percent_bw, two.grf_percent_bw)
        for part in ("gravitational", "centripetal"):
            rows[f"{part}_percent_bw"][speed] = _rms(
                one.components_percent_bw[part], two.components_percent_bw[part]
            )
    return {"rows": rows, "runs": runs}


LABELS = {
    "velocity_m_s": "Hip velocity (m/s)",
    "grf_percent_bw": "GRF (% BW)",
    "gravitational_percent_bw": "Gravitational GRF (% BW)",
    "centripetal_percent_bw": "Centripetal GRF (% BW)",
}


def markdown(result: dict) -> str:
    lines = [
        "| quantity | axis | slow: ours | slow: thesis | natural: ours | natural: thesis | fast: ours | fast: thesis |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for key, label in LABELS.items():
        for axis, axis_name in ((0, "x"), (1, "y")):
            cells = []
            for speed in SPEEDS:
                cells += [
                    f"{result['rows'][key][speed][axis]:.2f}",
                    f"{THESIS_TABLE_3_3[key][speed][axis]:.2f}",
                ]
            lines.append(f"| {label} | {axis_name} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "| speed | model | θ0 (deg) | ω0 (deg/s) | step (s) | max vertical GRF (% BW) | min vertical GRF (% BW) | peak hip moment (N·m) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for speed, pair in result["runs"].items():
        for run in pair:
            lines.append(
                f"| {speed} | {run.model} | {math.degrees(run.theta0_rad):.2f} | "
                f"{math.degrees(run.omega0_rad_s):.1f} | {run.step_s:.3f} | "
                f"{run.grf_percent_bw[:, 1].max():.1f} | {run.grf_percent_bw[:, 1].min():.1f} | "
                f"{np.abs(run.simulation.joint_moments_Nm).max():.1f} |"
            )
    return "\n".join(lines)


def main() -> int:
    print(markdown(table_3_3()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
