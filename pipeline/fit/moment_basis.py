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


def local_basis(nodes_s: np.ndarray, time_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(Ly, Lc), each (n_times, n_nodes): the spline at `time_s` as Ly @ values + Lc @ c, c the
    spline's second derivatives at the nodes. Each row has 2 + 2 entries (the interval's two ends),
    so the optimiser sees the moments as LOCAL functions of its variables; with c tied to the
    values by `continuity_rows` it is the same not-a-knot spline as `basis`."""
    t_n, t = np.asarray(nodes_s, float), np.asarray(time_s, float)
    i = np.clip(np.searchsorted(t_n, t, side="right") - 1, 0, len(t_n) - 2)
    h = t_n[i + 1] - t_n[i]
    a, b = (t_n[i + 1] - t) / h, (t - t_n[i]) / h
    rows = np.arange(len(t))
    ly, lc = np.zeros((len(t), len(t_n))), np.zeros((len(t), len(t_n)))
    ly[rows, i], ly[rows, i + 1] = a, b
    lc[rows, i], lc[rows, i + 1] = (a**3 - a) * h**2 / 6.0, (b**3 - b) * h**2 / 6.0
    return ly, lc


def continuity_rows(nodes_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(Ty, Tc), each (n_nodes, n_nodes): Ty @ values + Tc @ c = 0 are the spline's conditions —
    second-derivative continuity at the interior nodes (the first derivative's continuity in terms
    of c) and not-a-knot (third derivative continuous at the second and last-but-one nodes)."""
    t_n = np.asarray(nodes_s, float)
    n, h = len(t_n), np.diff(t_n)
    ty, tc = np.zeros((n, n)), np.zeros((n, n))
    for k in range(1, n - 1):
        tc[k - 1, k - 1 : k + 2] = h[k - 1], 2.0 * (h[k - 1] + h[k]), h[k]
        ty[k - 1, k - 1 : k + 2] = -6.0 / h[k - 1], 6.0 / h[k - 1] + 6.0 / h[k], -6.0 / h[k]
    tc[n - 2, 0:3] = -1.0 / h[0], 1.0 / h[0] + 1.0 / h[1], -1.0 / h[1]
    tc[n - 1, n - 3 : n] = -1.0 / h[n - 3], 1.0 / h[n - 3] + 1.0 / h[n - 2], -1.0 / h[n - 2]
    return ty, tc


def second_derivatives(nodes_s: np.ndarray, values: np.ndarray) -> np.ndarray:
    """(n_nodes, n_joints) the not-a-knot spline's second derivatives at its nodes."""
    spline = CubicSpline(np.asarray(nodes_s, float), np.asarray(values, float), bc_type="not-a-knot")
    return np.asarray(spline(np.asarray(nodes_s, float), 2), float)
