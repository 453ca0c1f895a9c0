"""Joint moments as cubic splines through equally or unequally spaced nodes (thesis §4.5.1).

The thesis defines each joint moment by nodes (21 per joint in single support, 6 in double support)
interpolated with MATLAB's `spline`: a not-a-knot cubic spline (de Boor 1978). MATLAB's rules for few
nodes are kept: 2 nodes give the straight line, 3 nodes the parabola through them, 4 or more the
not-a-knot cubic. Outside the node range the end polynomials are continued (as `spline`/`ppval` do).

The schedule is stored in piecewise-polynomial form so that compiled code can evaluate it:
`breaks_s (p+1,)` and `coefs (p, 4, n_joints)` with, on piece i,
M(t) = c0 + c1·s + c2·s² + c3·s³, s = t − breaks_s[i].
`evaluate_kernel(breaks_s, coefs, t, out)` is the compiled evaluation the integrators call.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import ArrayLike
from scipy.interpolate import CubicSpline

from gaitlab.pipeline.errors import GaitlabError


@njit(inline="always")
def piece_index_kernel(breaks_s: np.ndarray, t: float) -> int:
    """Index of the polynomial piece for time t (end pieces continue outside the breaks)."""
    p = breaks_s.shape[0] - 1
    if t <= breaks_s[1] or p == 1:
        return 0
    if t >= breaks_s[p - 1]:
        return p - 1
    lo, hi = 1, p - 1
    while hi - lo > 1:  # breaks_s[lo] <= t < breaks_s[hi]
        mid = (lo + hi) // 2
        if breaks_s[mid] <= t:
            lo = mid
        else:
            hi = mid
    return lo


@njit(inline="always")
def evaluate_kernel(breaks_s: np.ndarray, coefs: np.ndarray, t: float, out: np.ndarray) -> None:
    """Write M(t) (n_joints,) into `out`; `coefs` (p, 4, n_joints)."""
    i = piece_index_kernel(breaks_s, t)
    s = t - breaks_s[i]
    for j in range(coefs.shape[2]):
        out[j] = coefs[i, 0, j] + s * (coefs[i, 1, j] + s * (coefs[i, 2, j] + s * coefs[i, 3, j]))


_evaluate_entry = njit(cache=True)(evaluate_kernel.py_func)


@dataclass(frozen=True)
class MomentSchedule:
    """Joint moments M_1 … M_n (N·m) as a piecewise cubic in time; joint 1 is the ground pivot."""

    breaks_s: np.ndarray  # (p+1,) strictly increasing
    coefs: np.ndarray  # (p, 4, n_joints), ascending powers of (t − breaks_s[i])

    @property
    def n_joints(self) -> int:
        return int(self.coefs.shape[2])

    @classmethod
    def from_nodes(cls, times_s: ArrayLike, nodes_Nm: ArrayLike) -> MomentSchedule:
        """Not-a-knot cubic spline through `nodes_Nm (m, n_joints)` at `times_s (m,)`, as MATLAB `spline`."""
        times = np.asarray(times_s, dtype=float)
        nodes = np.asarray(nodes_Nm, dtype=float)
        if nodes.ndim == 1:
            nodes = nodes[:, None]
        if times.ndim != 1 or nodes.ndim != 2 or nodes.shape[0] != times.shape[0]:
            raise GaitlabError(
                f"moments: times_s has {times.shape} entries but nodes_Nm has shape "
                f"{nodes.shape}; give one row of joint moments per node time"
            )
        if times.shape[0] < 2:
            raise GaitlabError("moments: give at least 2 node times (or no moments at all for zero)")
        if not (np.all(np.isfinite(times)) and np.all(np.isfinite(nodes))):
            raise GaitlabError("moments: node times and values must be finite numbers (found NaN/inf)")
        if np.any(np.diff(times) <= 0):
            raise GaitlabError("moments: node times_s must be strictly increasing")
        spline = CubicSpline(times, nodes, axis=0, bc_type="not-a-knot")
        # scipy stores c[k, i, j] for power (3 - k); reorder to ascending powers (p, 4, n).
        coefs = np.ascontiguousarray(np.transpose(spline.c[::-1], (1, 0, 2)))
        return cls(np.ascontiguousarray(times), coefs)

    @classmethod
    def constant(cls, moments_Nm: ArrayLike) -> MomentSchedule:
        """Moments constant in time (n_joints,)."""
        values = np.asarray(moments_Nm, dtype=float).reshape(-1)
        if not np.all(np.isfinite(values)):
            raise GaitlabError("moments: values must be finite numbers (found NaN/inf)")
        coefs = np.zeros((1, 4, values.shape[0]))
        coefs[0, 0, :] = values
        return cls(np.array([0.0, 1.0]), coefs)

    @classmethod
    def zeros(cls, n_joints: int) -> MomentSchedule:
        return cls.constant(np.zeros(n_joints))

    def __call__(self, time_s: ArrayLike) -> np.ndarray:
        """M at `time_s`: scalar → (n_joints,), array (k,) → (k, n_joints)."""
        times = np.asarray(time_s, dtype=float)
        flat = np.atleast_1d(times).reshape(-1)
        out = np.empty((flat.shape[0], self.n_joints))
        for row, t in enumerate(flat):
            _evaluate_entry(self.breaks_s, self.coefs, float(t), out[row])
        return out[0] if times.ndim == 0 else out
