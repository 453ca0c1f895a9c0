"""The fit benchmark's baseline: another checkout of gaitlab fitting the same subject, side by side.

`BaselineFitter(checkout)` starts one Python process in that checkout (its own import names: the
old layout `pipeline.fit`, or `gaitlab.pipeline.fit`) and asks it for one fit at a time, so that its
fits interleave with this checkout's in the same run and share the machine's load. Each answer is
(wall s, least-squares cost, Table 6.1 summary) measured inside the baseline process.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

from gaitlab.pipeline.errors import GaitlabError

_SERVER = r"""
import json, sys, time
try:
    from pipeline.fit import fit_subject
except ImportError:
    from gaitlab.pipeline.fit import fit_subject
for line in sys.stdin:
    request = json.loads(line)
    t0 = time.perf_counter()
    doc = fit_subject(request["subject"], model=request["model"])
    wall = time.perf_counter() - t0
    print(json.dumps({"wall_s": wall, "cost": doc["cost"]["objective_least_squares"],
                      "summary": doc["summary"]}), flush=True)
"""


class BaselineFitter:
    """One long-lived process fitting in the checkout `folder` (see the module docstring)."""

    def __init__(self, folder: Path) -> None:
        if not (folder / "pipeline" / "fit").is_dir():
            raise GaitlabError(
                f"the baseline checkout {folder} has no pipeline/fit; point "
                "GAITLAB_BENCH_BASELINE at a gaitlab checkout"
            )
        env = {**os.environ, "PYTHONPATH": str(folder)}
        self.process = subprocess.Popen(
            [sys.executable, "-c", _SERVER],
            cwd=folder,
            env=env,
            text=True,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
        )

    def fit(self, subject: dict, model: str) -> dict:
        assert self.process.stdin is not None and self.process.stdout is not None
        self.process.stdin.write(json.dumps({"subject": subject, "model": model}) + "\n")
        self.process.stdin.flush()
        line = self.process.stdout.readline()
        if not line:
            raise RuntimeError(f"the baseline fitter exited (code {self.process.wait()})")
        return json.loads(line)

    def close(self) -> None:
        if self.process.stdin is not None:
            self.process.stdin.close()
        self.process.wait(timeout=30)


def baseline_folder() -> Path | None:
    """The checkout named by GAITLAB_BENCH_BASELINE (today's code before a change), or None."""
    value = os.environ.get("GAITLAB_BENCH_BASELINE")
    return Path(value).resolve() if value else None
