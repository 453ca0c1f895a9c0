"""Lab axes of a trial: which lab axis is up and which way the subject walks.

`LabAxes` is shared by every step after reading; `detect_lab_axes` (plates' normals / gravity for
the vertical, pelvis travel for the progression) fills it.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class LabAxes:
    vertical: str            # "+z", "-z", "+y", "-y", "+x" or "-x": the lab axis pointing up
    progression: str         # the lab axis (horizontal) along which the subject walks, with sign

    @property
    def vertical_unit(self) -> np.ndarray:
        """(3,) unit vector of the upward direction in lab coordinates."""
        return axis_unit(self.vertical)

    @property
    def progression_unit(self) -> np.ndarray:
        """(3,) unit vector of the walking direction in lab coordinates."""
        return axis_unit(self.progression)

    def to_sagittal(self, points_mm: np.ndarray) -> np.ndarray:
        """(..., 3) lab points → (..., 2) [along progression, up], no origin shift."""
        basis = np.stack([self.progression_unit, self.vertical_unit], axis=1)  # (3, 2)
        return points_mm @ basis


def axis_unit(axis: str) -> np.ndarray:
    """'+z' → (0, 0, 1), '-x' → (-1, 0, 0)."""
    sign = {"+": 1.0, "-": -1.0}[axis[0]]
    unit = np.zeros(3)
    unit["xyz".index(axis[1])] = sign
    return unit
