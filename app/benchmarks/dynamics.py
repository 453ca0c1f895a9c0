"""`gaitlab bench dynamics`: a Model 5 single-support simulation in the compiled engine, against a plain
NumPy version of the same equations under `scipy.integrate.solve_ivp` and against OpenSim.

The case: Model 5 (7 segments, HAT as a zero-length segment with a perpendicular CM offset) for a
1.75 m, 70 kg subject (Winter's table via `gaitlab.pipeline.models.ladder.build`), its Winter initial state,
0.36 s at 1 ms (RK4), moments from a 21-node not-a-knot spline (the ladder's stored plausible nodes,
scaled by 70/80 kg; a fixed synthetic spline if the ladder is not available), the stance foot held
flat throughout (the foot-flat sub-model, thesis §4.4.2, without release; in OpenSim the same hold is
a locked coordinate, in the plain version a dropped row). A last figure times the full foot-flat →
heel-rise run with its located release event (the engine only).

Accuracy is matched: a tight reference (plain right-hand side, DOP853, rtol = atol = 1e-13) gives the
engine's own error at 1 ms (max over the 10 ms samples); solve_ivp (DOP853) and OpenSim (its default
RungeKuttaMerson) are each run at the loosest tolerance from a ladder of tolerances that reaches an
error ≤ max(engine's error, 1e-7 rad) against their own tight references. Times are medians of
repeated runs; for the OpenSim ratio the OpenSim runs alternate with batches of 20 engine runs and
the engine's time is the median of those batches, so that the load of other processes on a shared
machine affects both alike. numba's compile (or cache load) time is measured once, excluded from the
timings and reported.
"""

from __future__ import annotations

import importlib.util
import statistics
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from gaitlab.pipeline.dynamics.chain_model import Chain
from gaitlab.pipeline.dynamics.foot_constraint import Hold, flat_foot
from gaitlab.pipeline.dynamics.moment_splines import MomentSchedule
from gaitlab.pipeline.dynamics.plain_reference import simulate_plain
from gaitlab.pipeline.dynamics.simulation import Simulation, simulate
from gaitlab.pipeline.models.ladder import build
from gaitlab.pipeline.models.plausible_moments import plausible_moment_nodes

DURATION_S, DT_S, HEIGHT_M, MASS_KG = 0.36, 1e-3, 1.75, 70.0
SAMPLE_EVERY = 10  # accuracy compared every 10 ms
TOLERANCES = (1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11)
REPEATS = 5


def model5_case() -> tuple[Chain, np.ndarray, np.ndarray, MomentSchedule, str]:
    model = build("model5", height_m=HEIGHT_M, mass_kg=MASS_KG)
    times, nodes = plausible_moment_nodes("model5")
    schedule = MomentSchedule.from_nodes(times, nodes * MASS_KG / 80.0)
    return (
        model.chain,
        np.array(model.initial_theta_rad),
        np.array(model.initial_omega_rad_s),
        schedule,
        "ladder model5 (Winter 1.75 m, 70 kg), stored plausible moment nodes",
    )


CPU: dict[str, float] = {}  # label → median CPU time of the process (s), filled by _median_time


def _median_time(action: Callable[[], object], repeats: int = REPEATS, label: str = "") -> float:
    """Median wall time (s); the median CPU time of this process goes to CPU[label] (less affected
    by other processes' load on a shared machine: all three simulators run in this process)."""
    wall, cpu = [], []
    for _ in range(repeats):
        start, start_cpu = time.perf_counter(), time.process_time()
        action()
        wall.append(time.perf_counter() - start)
        cpu.append(time.process_time() - start_cpu)
    CPU[label] = statistics.median(cpu)
    return statistics.median(wall)


FOOT_FLAT = Hold(segment=0, joint=0, release_at_pivot=False, contact_side=-1.0, name="foot_flat")


def _engine(
    chain: Chain, theta0: np.ndarray, omega0: np.ndarray, schedule: MomentSchedule, dt_s: float = DT_S
) -> Simulation:
    return simulate(
        chain, theta0, omega0, schedule, DURATION_S, dt_s, holds=[FOOT_FLAT], stop_when_unloaded=False
    )


def _plain(
    chain: Chain,
    theta0: np.ndarray,
    omega0: np.ndarray,
    schedule: MomentSchedule,
    tol: float,
    t_eval: np.ndarray,
) -> np.ndarray:
    breaks, nodes = schedule.breaks_s, schedule(schedule.breaks_s)
    return (
        simulate_plain(
            chain,
            theta0,
            omega0,
            breaks,
            nodes,
            duration_s=DURATION_S,
            t_eval=t_eval,
            rtol=tol,
            atol=tol,
            held=(0,),
        )
        .y[: chain.n]
        .T
    )


def _loosest(run: Callable[[float], np.ndarray], reference: np.ndarray, target: float) -> tuple[float, float]:
    """The loosest tolerance whose error against `reference` is ≤ target: (tolerance, error)."""
    error = np.inf
    for tol in TOLERANCES:
        error = float(np.max(np.abs(run(tol) - reference)))
        if error <= target:
            return tol, error
    return TOLERANCES[-1], error


def run() -> list[dict[str, Any]]:
    chain, theta0, omega0, schedule, label = model5_case()
    start = time.perf_counter()
    sim = _engine(chain, theta0, omega0, schedule)  # numba: load the cache, or compile
    first_call_s = time.perf_counter() - start
    if not sim.ok:
        raise RuntimeError(f"benchmark case does not run: {sim.message}")
    t_eval = sim.time_s[::SAMPLE_EVERY]
    reference = _plain(chain, theta0, omega0, schedule, 1e-13, t_eval)
    engine_error = float(np.max(np.abs(sim.theta_rad[::SAMPLE_EVERY] - reference)))
    target = max(engine_error, 1e-7)
    plain_tol, plain_error = _loosest(
        lambda tol: _plain(chain, theta0, omega0, schedule, tol, t_eval), reference, target
    )
    engine_s = (
        _median_time(lambda: [_engine(chain, theta0, omega0, schedule) for _ in range(20)], label="engine")
        / 20
    )
    CPU["engine"] /= 20
    plain_s = _median_time(lambda: _plain(chain, theta0, omega0, schedule, plain_tol, t_eval), 3, "plain")
    figures = [
        _figure(
            f"Model 5 single support, compiled engine (RK4 1 ms, {DURATION_S} s; {label})",
            engine_s * 1e3,
            "goal",
            1.0,
            "ms",
            "≤ 1 ms per simulation",
        ),
        _figure(
            "compiled engine vs plain NumPy + solve_ivp (DOP853) at matched accuracy",
            engine_s * 1e3,
            f"plain NumPy + solve_ivp DOP853 rtol=atol={plain_tol:g}",
            plain_s * 1e3,
            "ms",
            "≥ 50× faster (ratio ≤ 0.02)",
        ),
        _figure(
            "same, CPU time of the process (less sensitive to other processes' load)",
            CPU["engine"] * 1e3,
            "plain NumPy + solve_ivp, CPU time",
            CPU["plain"] * 1e3,
            "ms",
            "≥ 50× faster (ratio ≤ 0.02)",
        ),
        _figure(
            "engine error at 1 ms against the tight reference (max over 10 ms samples)",
            engine_error,
            f"solve_ivp error at rtol={plain_tol:g}",
            plain_error,
            "rad",
            "~1e-7 rad, matched",
        ),
        _figure(
            "numba first call in this process (cache load, or compile if no cache), excluded above",
            first_call_s,
            "one warm simulation",
            engine_s,
            "s",
            "cache=True: compile once per machine",
        ),
    ]
    figures += _opensim_figures(chain, theta0, omega0, schedule, engine_s, target)
    figures.append(_held_foot_figure(chain, theta0, omega0, schedule, engine_s))
    return figures


def _opensim_figures(
    chain: Chain,
    theta0: np.ndarray,
    omega0: np.ndarray,
    schedule: MomentSchedule,
    engine_s: float,
    target: float,
) -> list[dict[str, Any]]:
    if importlib.util.find_spec("opensim") is None:  # the `bench` extra is not installed
        return [
            _figure(
                "compiled engine vs OpenSim: SKIPPED (opensim is not installed; pip install -e '.[bench]')",
                engine_s * 1e3,
                "OpenSim",
                float("nan"),
                "ms",
                "≥ 30×",
            )
        ]
    # deferred: opensim is optional (the `bench` extra) and imports in seconds
    from gaitlab.app.benchmarks import _opensim_chain as osim_chain  # noqa: PLC0415

    model = osim_chain.build_model(chain, schedule, DURATION_S)

    def opensim(accuracy: float) -> tuple[np.ndarray, float, float]:
        return osim_chain.simulate(chain, schedule, theta0, omega0, DURATION_S, accuracy, model, held=(0,))

    tight = opensim(1e-12)[0]
    accuracy, error = _loosest(lambda acc: opensim(acc)[0], tight, target)
    runs, engine_wall, engine_cpu = [], [], []
    for _ in range(REPEATS):  # OpenSim runs alternate with batches of engine runs: a shared machine's
        runs.append(opensim(accuracy))  # load then weighs on both sides of the ratio alike
        engine_wall.append(
            _median_time(
                lambda: [_engine(chain, theta0, omega0, schedule) for _ in range(20)],
                1,
                "engine_beside_opensim",
            )
            / 20
        )
        engine_cpu.append(CPU["engine_beside_opensim"] / 20)
    wall = statistics.median(run[1] for run in runs)  # times of the Manager's initialise + integrate
    CPU["opensim"] = statistics.median(run[2] for run in runs)
    engine_s, CPU["engine_beside_opensim"] = statistics.median(engine_wall), statistics.median(engine_cpu)
    engine_final = _engine(chain, theta0, omega0, schedule, DT_S / 8).theta_rad[-1]
    return [
        _figure(
            "compiled engine vs OpenSim 4.6 forward simulation (same chain, matched accuracy; engine timed "
            "between the OpenSim runs)",
            engine_s * 1e3,
            f"OpenSim Manager RungeKuttaMerson accuracy={accuracy:g} (final-angle error {error:.1e} rad)",
            wall * 1e3,
            "ms",
            "≥ 30× faster (ratio ≤ 0.033)",
        ),
        _figure(
            "same, CPU time of the process",
            CPU["engine_beside_opensim"] * 1e3,
            "OpenSim, CPU time",
            CPU["opensim"] * 1e3,
            "ms",
            "≥ 30× faster (ratio ≤ 0.033)",
        ),
        _figure(
            "same chain: |θ_engine − θ_OpenSim| at 0.36 s (OpenSim moments: cubic spline through the "
            "engine's, 2 ms samples)",
            float(np.max(np.abs(engine_final - tight))),
            "target accuracy",
            target,
            "rad",
            "agreement of the two simulators",
        ),
    ]


def _held_foot_figure(
    chain: Chain, theta0: np.ndarray, omega0: np.ndarray, schedule: MomentSchedule, engine_s: float
) -> dict[str, Any]:
    hold = flat_foot(chain, theta0)

    def action() -> Simulation:
        return simulate(
            chain, theta0, omega0, schedule, DURATION_S, DT_S, holds=[hold], stop_when_unloaded=False
        )

    sim = action()
    if not sim.ok:
        raise RuntimeError(f"benchmark case does not run: {sim.message}")
    held_s = _median_time(lambda: [action() for _ in range(20)]) / 20
    events = ", ".join(f"{e.name} at {e.time_s:.4f} s" for e in sim.events) or "no event"
    return _figure(
        f"Model 5 foot flat → heel rise in one run (release located: {events})",
        held_s * 1e3,
        "foot held throughout",
        engine_s * 1e3,
        "ms",
        "≤ 1 ms per simulation",
    )


def _figure(
    name: str, value: float, baseline_name: str, baseline_value: float, unit: str, goal: str
) -> dict[str, Any]:
    ratio = value / baseline_value if baseline_value and np.isfinite(baseline_value) else None
    figure = {
        "name": name,
        "value": float(f"{value:.6g}"),
        "unit": unit,
        "baseline_name": baseline_name,
        "baseline_value": float(f"{baseline_value:.6g}") if np.isfinite(baseline_value) else None,
        "ratio": None if ratio is None else float(f"{ratio:.4g}"),
        "goal": goal,
    }
    if ratio and unit == "ms" and ratio > 0 and baseline_name != "goal":
        figure["speedup"] = float(f"{1.0 / ratio:.4g}")
    return figure


if __name__ == "__main__":
    import json

    print(json.dumps(run(), indent=2))
