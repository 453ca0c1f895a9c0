"""`gaitlab warm-up`: pay the first-use cost now — numba compiles the dynamics engine's kernels
(cached on disk) and CasADi loads — by fitting the shipped demo trial once and calling the kernels a
fit does not use once (`compile_other_kernels`), so that the first real fit or simulation does not
wait for it. `make install`/`make serve` run it once after installing. Measured on the
2-core machine: 36 s with a cold cache in a fresh clone when quiet (up to ~200 s under load); a
second warm-up takes about as long as a warm fit (a few seconds).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from gaitlab.app.cli import fit  # the same code path as `gaitlab fit` (whatever it composes)
from gaitlab.app.cli.demo import STATIC, WALK
from gaitlab.pipeline.dynamics.closed_chain import constrained_dynamics
from gaitlab.pipeline.dynamics.moment_splines import MomentSchedule
from gaitlab.pipeline.dynamics.open_chain import forward_dynamics
from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.models.ladder import LADDER, build, simulate_model


def register(parser: argparse.ArgumentParser) -> None:
    """`gaitlab warm-up`'s arguments (its one-line help is in gaitlab.app.cli.main.COMMANDS)."""
    parser.description = __doc__.splitlines()[0]
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if not WALK.exists() or not STATIC.exists():
        raise GaitlabError(f"the demo trial {WALK} is missing; reinstall from a full checkout")
    started = time.monotonic()
    print(
        "gaitlab warm-up: compiling the dynamics engine with one fit of the demo trial "
        "(a few minutes the first time, cached afterwards)",
        file=sys.stderr,
        flush=True,
    )
    subject = {
        "schema": "gaitlab.subject.v1",
        "id": "warm-up",
        "height_m": 1.76,
        "mass_kg": 74.0,
        "trials": [str(WALK)],
        "static": str(STATIC),
    }
    with tempfile.TemporaryDirectory(prefix="gaitlab-warm-up-") as folder:
        path = Path(folder) / "subject.json"
        path.write_text(json.dumps(subject), encoding="utf-8")
        fit_parser = argparse.ArgumentParser(prog="gaitlab fit")
        fit.register(fit_parser)  # `gaitlab fit`'s own defaults, whatever options it grows
        fit.run(fit_parser.parse_args([str(path), "-o", str(Path(folder) / "fit.json")]))
    compile_other_kernels()
    print(f"gaitlab warm-up: done in {time.monotonic() - started:.0f} s", file=sys.stderr, flush=True)
    return 0


def compile_other_kernels() -> None:
    """Call once each engine kernel a fit does not (numba compiles a kernel at its first call): the
    ladder models' runs (`gaitlab simulate`), the moment splines' evaluation, the open chain's
    forward dynamics and the constrained dynamics with holds (inverse dynamics, the engine checks)."""
    for name in LADDER:
        simulate_model(build(name), duration_s=0.05)
    model = build("model5")
    zeros = np.zeros(model.n)
    MomentSchedule.zeros(model.n)(0.0)
    forward_dynamics(model.chain, model.initial_theta_rad, zeros, zeros)
    constrained_dynamics(model.chain, model.initial_theta_rad, zeros, zeros, closed=False)
