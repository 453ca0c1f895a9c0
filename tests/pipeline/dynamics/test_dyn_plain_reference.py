"""The plain NumPy + solve_ivp version (the benchmark baseline) agrees with the compiled engine."""

from __future__ import annotations

import numpy as np
from dyn_chains import MODEL5_OMEGA0, MODEL5_THETA0, model5

from gaitlab.pipeline.dynamics.foot_constraint import Hold
from gaitlab.pipeline.dynamics.moment_splines import MomentSchedule
from gaitlab.pipeline.dynamics.plain_reference import simulate_plain
from gaitlab.pipeline.dynamics.simulation import simulate


def test_plain_reference_matches_the_engine_free_and_with_the_foot_held():
    chain = model5()
    times = np.linspace(0.0, 0.1, 6)
    nodes = np.outer(np.cos(times * 20.0), [0.0, -40.0, 20.0, -15.0, 10.0, 5.0, 1.0])
    schedule = MomentSchedule.from_nodes(times, nodes)
    omega0 = MODEL5_OMEGA0 * 0.5
    for held in ((), (0,)):
        holds = [Hold(0, 0, release_at_pivot=False, name="foot")] if held else []
        sim = simulate(
            chain, MODEL5_THETA0, omega0, schedule, 0.1, 2.5e-4, holds=holds, stop_when_unloaded=False
        )
        plain = simulate_plain(
            chain,
            MODEL5_THETA0,
            omega0,
            times,
            nodes,
            duration_s=0.1,
            t_eval=sim.time_s[::40],
            rtol=1e-12,
            atol=1e-12,
            held=held,
        )
        assert plain.success
        assert np.max(np.abs(plain.y[: chain.n].T - sim.theta_rad[::40])) < 1e-7
