"""Re-simulate a fitted stage through the dynamics ENGINE (`gaitlab.pipeline.dynamics.simulation.simulate`).

The fit's `predicted` block is this simulation sampled at the data frames, so re-running it on a
stored `solution` reproduces `predicted` exactly (same engine, same grid, deterministic). The
optimiser's own trajectory (multiple shooting, `symbolic_chain`) is compared with it as a check:
`max_gap_rad` is the largest angle difference between the two.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gaitlab.pipeline.dynamics.closed_chain import ClosedLoop, make_loop
from gaitlab.pipeline.dynamics.moment_splines import MomentSchedule
from gaitlab.pipeline.dynamics.simulation import Simulation, simulate
from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.fit.multiple_shooting import Stage, SubPhase


@dataclass(frozen=True)
class SubPhaseRun:
    sub: SubPhase
    states: np.ndarray  # (N+1, 2n) θ, ω at the sub-phase's nodes
    moments_Nm: np.ndarray  # (N+1, n) chain joint moments M_1 … M_n at the nodes
    grf_total_N: np.ndarray  # (N+1, 2) total ground reaction (incl. mass resting on the floor)
    grf_trail_N: np.ndarray | None  # (N+1, 2) force at the held far end (closed chains)


def chain_nodes(stage: Stage, sub: SubPhase, nodes_Nm: np.ndarray) -> np.ndarray:
    """(n_nodes, n) stage moment nodes on the sub-phase chain's joints (0 at a free pivot)."""
    cols = [
        nodes_Nm[:, stage.joint_names.index(j)] if j in stage.joint_names else np.zeros(len(nodes_Nm))
        for j in sub.model.joint_names
    ]  # a joint the stage does not actuate: 0
    return np.stack(cols, axis=1)


def _constraint(sub: SubPhase, x0: np.ndarray) -> ClosedLoop | None:
    """The engine's loop closure: the far end held where the state puts it. The engine solves two
    dependent segments from it (default the last two); with a trailing toe the foot–toe pair passes
    through straight during push-off (a branch flip of that solution), so there the trailing tibia and
    foot are the dependent pair (the dynamics do not depend on the choice)."""
    if not sub.model.closed:
        return None
    n = sub.model.n
    return make_loop(sub.model.chain, x0[:n], dependent=(n - 3, n - 2) if sub.model.has_toe else None)


def next_initial_state(a: SubPhase, b: SubPhase, xa_end: np.ndarray) -> np.ndarray:
    """Sub-phase b's initial state from a's final one (freed links start at rest at their held angle)."""
    na, nb = a.model.n, b.model.n
    x = np.zeros(2 * nb)
    for i, name in enumerate(b.model.segment_names):
        if name in a.model.segment_names:
            ia = a.model.segment_names.index(name)
            x[i], x[nb + i] = xa_end[ia], xa_end[na + ia]
        else:
            x[i] = a.fixed_angles_rad[name] - b.model.angle_offset_rad[i]
    return x


def run_subphase(stage: Stage, sub: SubPhase, x0: np.ndarray, nodes_Nm: np.ndarray) -> SubPhaseRun:
    n = sub.model.n
    t0 = float(sub.time_s[0])
    dt = float(np.median(np.diff(sub.time_s))) / stage.n_sub
    schedule = MomentSchedule.from_nodes(stage.node_times_s - t0, chain_nodes(stage, sub, nodes_Nm))
    duration = float(sub.time_s[-1] - t0)
    sim: Simulation = simulate(
        sub.model.chain,
        x0[:n],
        x0[n:],
        schedule,
        duration,
        dt,
        method="rk4",
        constraint=_constraint(sub, x0),
        stop_when_unloaded=False,
    )
    k = len(sub.time_s)
    idx = np.round((sub.time_s - t0) / dt).astype(int)
    if not sim.ok or len(sim.time_s) <= idx[-1]:
        raise GaitlabError(
            f"the fitted {sub.model.name} phase diverges when re-simulated "
            f"({sim.message}); the fit cannot be trusted for this trial"
        )
    states = np.concatenate([sim.theta_rad[idx], sim.omega_rad_s[idx]], axis=1)
    grf = sim.grf_N[idx] + np.array([0.0, sub.model.static_mass_kg * sub.model.chain.gravity_m_s2])
    trail = None if sim.grf_trail_N is None else sim.grf_trail_N[idx]
    assert states.shape[0] == k
    return SubPhaseRun(sub, states, sim.joint_moments_Nm[idx], grf, trail)


def run_stage(
    stage: Stage, x0: np.ndarray, nodes_Nm: np.ndarray, starts: list[np.ndarray] | None = None
) -> tuple[SubPhaseRun, ...]:
    """Every sub-phase in turn. Sub-phase j > 0 starts from `starts[j]` (the optimiser's state at
    that boundary) when given, else from the previous sub-phase's final engine state. Shooting the
    strongly unstable chain across a whole half cycle amplifies the engine's closed-chain projection
    (~1e-5 rad) by ~10³; restarting each sub-phase keeps `predicted` on the fitted solution, and
    `boundary_gaps` reports how far each restart is from the previous sub-phase's end. A sub-phase
    the engine cannot re-simulate (it diverges, or its loop cannot close) is a GaitlabError: the fit
    is not physically usable there (`subject_fit` then fits a toe-rocker stage again with the MET
    held)."""
    runs: list[SubPhaseRun] = []
    x = np.asarray(x0, float)
    for j, sub in enumerate(stage.subphases):
        if j > 0:
            x = (
                np.asarray(starts[j], float)
                if starts is not None
                else next_initial_state(stage.subphases[j - 1], sub, runs[-1].states[-1])
            )
        runs.append(run_subphase(stage, sub, x, np.asarray(nodes_Nm, float)))
    return tuple(runs)


def boundary_gaps(stage: Stage, runs: tuple[SubPhaseRun, ...]) -> list[float]:
    """Max |θ| difference (rad) between each sub-phase's start and the previous one's engine end."""
    gaps = []
    for j in range(1, len(runs)):
        a, b = stage.subphases[j - 1], stage.subphases[j]
        expected = next_initial_state(a, b, runs[j - 1].states[-1])
        gaps.append(float(np.max(np.abs(runs[j].states[0, : b.model.n] - expected[: b.model.n]))))
    return gaps
