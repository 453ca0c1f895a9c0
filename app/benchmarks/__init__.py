"""Benchmarks run by `gaitlab bench NAME`: one module per NAME exposing `run() -> list[dict]`.

Each figure is a dict `{name, value, unit, baseline_name, baseline_value, ratio, goal}`: a measured
value next to the baseline it is compared with, measured in the same run (never a timed assertion).
"""

from __future__ import annotations

import pkgutil

FIGURE_KEYS = ("name", "value", "unit", "baseline_name", "baseline_value", "ratio", "goal")


def available() -> list[str]:
    """Names of the benchmark modules in this package."""
    return sorted(module.name for module in pkgutil.iter_modules(__path__) if not module.name.startswith("_"))
