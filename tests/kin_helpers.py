"""Small builders shared by the kinematics tests (markers, pelvis, hips, joint centres)."""

from __future__ import annotations

import functools

import numpy as np

from gaitlab.pipeline.io.trial import Trial


def trial_from_points(
    points: dict[str, np.ndarray], descriptions: dict[str, str] | None = None, rate_hz: float = 100.0
) -> Trial:
    """A marker-only Trial from label → (n_frames, 3) (or (3,) for one frame)."""
    labels = list(points)
    stacked = np.stack([np.atleast_2d(np.asarray(points[k], float)) for k in labels], axis=1)
    described = tuple((descriptions or {}).get(k, "") for k in labels)
    return Trial(
        source_format="c3d",
        marker_rate_hz=rate_hz,
        marker_labels=tuple(labels),
        marker_descriptions=described,
        markers_mm=stacked,
        analog_rate_hz=None,
    )


@functools.cache
def read_real(path: str) -> Trial:
    """A real C3D read in-process (trusted test data), cached across tests."""
    from gaitlab.pipeline.io.c3d_reader import read_c3d

    return read_c3d(path)
