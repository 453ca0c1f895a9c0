"""Joint moments as cubic splines through equally spaced nodes (thesis §4.5.1, §5.4.1).

MATLAB's `spline` (not-a-knot end conditions, De Boor 1978) is linear in the node values, so the
moment at any set of instants is a fixed matrix times the nodes: M(t) = B(t) · nodes. The fit
builds B once per time grid; the optimiser then sees moments as linear functions of its nodes.
"""
from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicSpline

from gaitlab.pipeline.errors import GaitlabError


def node_times(start_s: float, end_s: float, n_nodes: int) -> np.ndarray:
    """(n_nodes,) equally spaced node instants from start to end inclusive (21 in SS, 6 in DS)."""
    if n_nodes < 4:
        raise GaitlabError(f"a moment spline needs at least 4 nodes (got {n_nodes})")
    if not end_s > start_s:
        raise GaitlabError(f"a phase must last a positive time (start {start_s} s, end {end_s} s)")
    return np.linspace(start_s, end_s, n_nodes)


def basis(nodes_s: np.ndarray, time_s: np.ndarray) -> np.ndarray:
    """(n_times, n_nodes) matrix B with B @ node_values = not-a-knot spline at `time_s`."""
    spline = CubicSpline(np.asarray(nodes_s, float), np.eye(len(nodes_s)), bc_type="not-a-knot")
    return np.asarray(spline(np.asarray(time_s, float)), dtype=float)


def evaluate(nodes_s: np.ndarray, values: np.ndarray, time_s: np.ndarray) -> np.ndarray:
    """(n_times, n_joints) moments from node values (n_nodes, n_joints)."""
    return basis(nodes_s, time_s) @ np.asarray(values, float)


def fit_nodes(nodes_s: np.ndarray, time_s: np.ndarray, moments: np.ndarray) -> np.ndarray:
    """(n_nodes, n_joints) least-squares node values reproducing moments (n_times, n_joints)."""
    b = basis(nodes_s, time_s)
    return np.linalg.lstsq(b, np.asarray(moments, float), rcond=None)[0]
