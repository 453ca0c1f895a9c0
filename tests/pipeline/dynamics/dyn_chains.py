"""Small inline chains for the engine's tests (thesis Tables 3.1, 4.1, 4.3; contract sign of e)."""

from __future__ import annotations

import numpy as np

from gaitlab.pipeline.dynamics.chain_model import Chain, Segment


def model1_like() -> Chain:
    """Table 3.1 leg with the rest of the body as a point mass at the hip (Model 1 as a 2-segment
    chain whose second segment is a point mass at its distal end: d = l = 0, I = 0)."""
    return Chain((Segment("leg", 12.88, 0.53, 0.0, 0.95, 1.25), Segment("body", 67.12, 0.0, 0.0, 0.0, 0.0)))


def model2() -> Chain:
    """Table 3.1: leg and HAT."""
    return Chain(
        (Segment("leg", 12.88, 0.53, 0.0, 0.95, 1.25), Segment("hat", 67.12, 0.32, 0.0, 0.85, 18.53))
    )


def model3() -> Chain:
    """Table 4.1: shank/foot, thigh, HAT."""
    return Chain(
        (
            Segment("shank", 4.88, 0.201, 0.0, 0.51, 0.22),
            Segment("thigh", 8.0, 0.233, 0.0, 0.41, 0.14),
            Segment("hat", 67.12, 0.337, 0.0, 0.90, 13.375),
        )
    )


def model5() -> Chain:
    """Table 4.3 (HAT: zero length, CM offset e beside the hip; θ_hat = −π/2 puts it upright)."""
    rows = [
        ("lead_foot", 1.160, 0.075, 0.000, 0.150, 0.006),
        ("lead_tibia", 3.720, 0.247, 0.000, 0.435, 0.064),
        ("lead_femur", 8.000, 0.233, 0.000, 0.410, 0.140),
        ("hat", 54.240, 0.000, 0.337, 0.000, 10.809),
        ("trail_femur", 8.000, 0.178, 0.000, 0.410, 0.140),
        ("trail_tibia", 3.720, 0.188, 0.000, 0.435, 0.064),
        ("trail_foot", 1.160, 0.075, 0.000, 0.150, 0.006),
    ]
    return Chain(tuple(Segment(*row) for row in rows))


# start of single support (rad, rad/s): foot flat behind the MET pivot, stance leg leaning back,
# HAT upright, swing leg behind and swinging forward
MODEL5_THETA0 = np.array([1.08, 0.20, 0.25, -np.pi / 2, 2.80, 2.34, 3.93])
MODEL5_OMEGA0 = np.array([0.0, -1.5, -1.5, 0.0, 3.0, 5.0, 3.0])


def four_bar() -> Chain:
    """A 4-segment closed chain (thesis §5.2.2, Figure 5.1) with distributed masses."""
    rows = [
        ("a", 3.0, 0.2, 0.01, 0.45, 0.05),
        ("b", 8.0, 0.2, -0.02, 0.42, 0.12),
        ("c", 8.0, 0.2, 0.0, 0.42, 0.12),
        ("d", 3.0, 0.2, 0.0, 0.45, 0.05),
    ]
    return Chain(tuple(Segment(*row) for row in rows))


# an inverted V like double support: lead leg up from joint 1, trailing leg down to the far end behind
FOUR_BAR_THETA0 = np.array([0.30, 0.20, np.pi - 0.10, np.pi - 0.60])
