"""`gaitlab bench process`: the whole `process` step on walk.c3d against ezc3d's raw read.

Baseline: `ezc3d.c3d(path, extract_forceplat_data=True)` in this process, the least any C3D-based
processing must spend. Measured in the same run, interleaved (raw, process, raw, process, …) so that
load from other processes affects both alike; the figure is the median of REPEATS. Goal: the whole
step (safe read in a child process + plates, events, joint centres, sagittal channels, document)
≤ 1.5× the raw read. A second figure isolates the steps after reading (the science) against the
same baseline.
"""

from __future__ import annotations

import functools
import statistics
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import ezc3d

from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.io.read import read_trial
from gaitlab.pipeline.process import process_read_trial, process_trial

REPEATS = 7
REPO = Path(__file__).resolve().parents[2]
CANDIDATES = (REPO / "tests" / "data" / "walk.c3d", REPO.parent / "shared" / "data" / "real" / "walk.c3d")


def trial_path() -> Path:
    for path in CANDIDATES:
        if path.exists():
            return path
    raise GaitlabError("walk.c3d is not in tests/data or ../shared/data/real; cannot benchmark")


def run() -> list[dict[str, Any]]:
    path = trial_path()
    process_trial(path)  # warm imports and caches
    raw, whole, after = [], [], []
    for _ in range(REPEATS):
        raw.append(_timed(lambda: ezc3d.c3d(str(path), extract_forceplat_data=True)))
        whole.append(_timed(lambda: process_trial(path)))
        trial = read_trial(path)
        after.append(_timed(functools.partial(process_read_trial, trial, path)))
    baseline = statistics.median(raw)
    return [
        _figure(f"process {path.name} (whole step)", statistics.median(whole), baseline, "≤ 1.5× raw read"),
        _figure(
            f"process {path.name} (steps after reading)",
            statistics.median(after),
            baseline,
            "small next to the read",
        ),
    ]


def _timed(action: Callable[[], object]) -> float:
    start = time.perf_counter()
    action()
    return time.perf_counter() - start


def _figure(name: str, value_s: float, baseline_s: float, goal: str) -> dict[str, Any]:
    return {
        "name": name,
        "value": round(value_s, 4),
        "unit": "s",
        "baseline_name": "ezc3d raw read (extract_forceplat_data=True), median",
        "baseline_value": round(baseline_s, 4),
        "ratio": round(value_s / baseline_s, 3),
        "goal": goal,
    }
