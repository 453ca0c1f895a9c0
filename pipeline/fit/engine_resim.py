"""Re-simulate a fitted stage through the dynamics ENGINE (`gaitlab.pipeline.dynamics.simulation.simulate`).

The fit's `predicted` block is this simulation sampled at the data frames, so re-running it on a
stored `solution` reproduces `predicted` exactly (same engine, same grid, deterministic). The
optimiser's own trajectory (multiple shooting, `symbolic_chain`) is compared with it as a check:
`max_gap_rad` is the largest angle difference between the two.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from gaitlab.pipeline.dynamics.chain_model import Chain, Segment
from gaitlab.pipeline.dynamics.moment_splines import MomentSchedule
from gaitlab.pipeline.dynamics.simulation import Simulation, simulate
from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.fit.multiple_shooting import Stage, SubPhase
from gaitlab.pipeline.fit.resimulate import next_initial_state

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class SubPhaseRun:
    sub: SubPhase
    states: np.ndarray  # (N+1, 2n) θ, ω at the sub-phase's nodes
    moments_Nm: np.ndarray  # (N+1, n) chain joint moments M_1 … M_n at the nodes
    grf_total_N: np.ndarray  # (N+1, 2) total ground reaction (incl. mass resting on the floor)
    grf_trail_N: np.ndarray | None  # (N+1, 2) force at the held far end (closed chains)
    engine: bool = True  # False: the engine's closure failed (toe rocker), the fit's own RK4 was used


def chain_of(sub: SubPhase) -> Chain:
    p = sub.model.params
    return Chain(
        tuple(
            Segment(name, p.m_kg[i], p.d_m[i], p.e_m[i], p.l_m[i], p.I_kgm2[i])
            for i, name in enumerate(sub.model.segment_names)
        ),
        p.gravity_m_s2,
    )


def chain_nodes(stage: Stage, sub: SubPhase, nodes_Nm: np.ndarray) -> np.ndarray:
    """(n_nodes, n) stage moment nodes on the sub-phase chain's joints (0 at a free pivot)."""
    cols = [
        nodes_Nm[:, stage.joint_names.index(j)] if j in stage.joint_names else np.zeros(len(nodes_Nm))
        for j in sub.model.joint_names
    ]  # a joint the stage does not actuate: 0
    return np.stack(cols, axis=1)


def _constraint(sub: SubPhase, x0: np.ndarray):
    """The engine's loop closure: the far end held where the state puts it. The engine solves two
    dependent segments from it (default the last two); with a trailing toe the foot–toe pair passes
    through straight during push-off (a branch flip of that solution), so there the trailing tibia and
    foot are the dependent pair (the dynamics do not depend on the choice)."""
    if not sub.model.closed:
        return None
    if not sub.model.has_toe:
        return "closed"
    from gaitlab.pipeline.dynamics.closed_chain import make_loop

    n = sub.model.n
    return make_loop(chain_of(sub), x0[:n], dependent=(n - 3, n - 2))


def run_subphase(stage: Stage, sub: SubPhase, x0: np.ndarray, nodes_Nm: np.ndarray) -> SubPhaseRun:
    n = sub.model.n
    t0 = float(sub.time_s[0])
    dt = float(np.median(np.diff(sub.time_s))) / stage.n_sub
    schedule = MomentSchedule.from_nodes(stage.node_times_s - t0, chain_nodes(stage, sub, nodes_Nm))
    duration = float(sub.time_s[-1] - t0)
    sim: Simulation = simulate(
        chain_of(sub),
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
    grf = sim.grf_N[idx] + np.array([0.0, sub.model.static_mass_kg * sub.model.params.gravity_m_s2])
    trail = None if sim.grf_trail_N is None else sim.grf_trail_N[idx]
    assert states.shape[0] == k
    return SubPhaseRun(sub, states, sim.joint_moments_Nm[idx], grf, trail)


def run_subphase_internal(stage: Stage, sub: SubPhase, x0: np.ndarray, nodes_Nm: np.ndarray) -> SubPhaseRun:
    """The same re-simulation with the fit's own equations (used only where the engine's loop closure
    fails on a toe-rocker sub-phase, `run_stage`)."""
    from gaitlab.pipeline.fit import moment_basis
    from gaitlab.pipeline.fit import symbolic_chain as sc
    from gaitlab.pipeline.fit.resimulate import integrate_subphase

    states = integrate_subphase(stage, sub, x0, nodes_Nm)
    n, p = sub.model.n, sub.model.params
    moments = moment_basis.basis(stage.node_times_s, sub.time_s) @ chain_nodes(stage, sub, nodes_Nm)
    grf, trail = [], []
    for x, m in zip(states, moments):
        th, om = list(x[:n]), list(x[n:])
        if sub.model.closed:
            alpha, lam = sc.forward_dynamics_closed(p, th, om, list(m), sc.NUMPY)
        else:
            alpha, lam = sc.forward_dynamics_open(p, th, om, list(m), sc.NUMPY), [0.0, 0.0]
        grf.append(sc.total_ground_force(p, th, om, alpha, sc.NUMPY, sub.model.static_mass_kg))
        trail.append(lam)
    return SubPhaseRun(
        sub,
        states,
        moments,
        np.array(grf, float),
        np.array(trail, float) if sub.model.closed else None,
        engine=False,
    )


def run_stage(
    stage: Stage, x0: np.ndarray, nodes_Nm: np.ndarray, starts: list[np.ndarray] | None = None
) -> tuple[SubPhaseRun, ...]:
    """Every sub-phase in turn. Sub-phase j > 0 starts from `starts[j]` (the optimiser's state at
    that boundary) when given, else from the previous sub-phase's final engine state. Shooting the
    strongly unstable chain across a whole half cycle amplifies the engine's closed-chain projection
    (~1e-5 rad) by ~10³; restarting each sub-phase keeps `predicted` on the fitted solution, and
    `boundary_gaps` reports how far each restart is from the previous sub-phase's end."""
    runs, x = [], np.asarray(x0, float)
    for j, sub in enumerate(stage.subphases):
        if j > 0:
            x = (
                np.asarray(starts[j], float)
                if starts is not None
                else next_initial_state(stage.subphases[j - 1], sub, runs[-1].states[-1])
            )
        try:
            runs.append(run_subphase(stage, sub, x, np.asarray(nodes_Nm, float)))
        except GaitlabError as error:
            if not sub.model.has_toe:
                raise
            # the engine re-closes its dependent pair at every step; with the massless toe near a
            # straight foot–toe line that projection can fail where the plain equations do not
            log.info(
                "%s: engine closure failed (%s); the fit's own RK4 re-simulates it", sub.model.name, error
            )
            runs.append(run_subphase_internal(stage, sub, x, np.asarray(nodes_Nm, float)))
    return tuple(runs)


def boundary_gaps(stage: Stage, runs: tuple[SubPhaseRun, ...]) -> list[float]:
    """Max |θ| difference (rad) between each sub-phase's start and the previous one's engine end."""
    gaps = []
    for j in range(1, len(runs)):
        a, b = stage.subphases[j - 1], stage.subphases[j]
        expected = next_initial_state(a, b, runs[j - 1].states[-1])
        gaps.append(float(np.max(np.abs(runs[j].states[0, : b.model.n] - expected[: b.model.n]))))
    return gaps
