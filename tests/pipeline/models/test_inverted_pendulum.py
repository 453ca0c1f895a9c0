"""Models 1 and 2 against the thesis's own closed forms (Eqs 3.8 and 3.33)."""

import numpy as np
import pytest

from gaitlab.pipeline.models.inverted_pendulum import (
    NATURAL_OMEGA0_MODEL1_RAD_S,
    NATURAL_OMEGA0_MODEL2_RAD_S,
    NATURAL_STEP_S,
    NATURAL_THETA0_RAD,
)
from gaitlab.pipeline.models.ladder import build, simulate_model
from gaitlab.pipeline.thesis.chapter3 import initial_velocity_for_cadence

G = 9.81


def test_model1_follows_eq_3_8_and_conserves_energy():
    model = build("model1")
    sim = simulate_model(model)
    seg = model.chain.segments[0]
    expected = seg.m_kg * G * seg.d_m / (seg.m_kg * seg.d_m**2 + seg.I_kgm2) * np.sin(sim.theta_rad[:, 0])
    assert np.max(np.abs(sim.alpha_rad_s2[:, 0] - expected)) < 1e-10
    kinetic_range = np.ptp(0.5 * (seg.m_kg * seg.d_m**2 + seg.I_kgm2) * sim.omega_rad_s[:, 0] ** 2)
    assert np.ptp(sim.energy_J) < 1e-6 * kinetic_range


def test_model2_follows_eq_3_33_with_the_hat_held_upright():
    model = build("model2")
    sim = simulate_model(model)
    leg, hat = model.chain.segments
    th, w = sim.theta_rad[:, 0], sim.omega_rad_s[:, 0]
    b11 = leg.m_kg * leg.d_m**2 + hat.m_kg * leg.l_m**2 + leg.I_kgm2
    b21 = hat.m_kg * leg.l_m * hat.d_m * np.cos(th)
    c1 = (leg.m_kg * leg.d_m + hat.m_kg * leg.l_m) * G * np.sin(th)
    c2 = hat.m_kg * leg.l_m * hat.d_m * np.sin(th) * w**2
    alpha1 = (c1 + c2) / (b11 + b21)  # rows of Eq. 3.33 with θ̈2 = 0 added
    assert np.max(np.abs(sim.alpha_rad_s2[:, 0] - alpha1)) < 1e-10
    assert np.max(np.abs(sim.joint_moments_Nm[:, 1] - (c2 - b21 * alpha1))) < 1e-9
    assert np.max(np.abs(sim.theta_rad[:, 1])) < 1e-12
    hip_moment = sim.joint_moments_Nm[:, 1]  # extensor (−) at the start, flexor (+) at the end (§3.6)
    assert hip_moment[0] < 0 < hip_moment[-1]


def test_model2_energy_changes_by_the_hip_moments_work():
    sim = simulate_model(build("model2"))
    power = sim.joint_moments_Nm[:, 1] * (
        sim.omega_rad_s[:, 0] - sim.omega_rad_s[:, 1]
    )  # Σ M_j (θ̇_{j−1} − θ̇_j)
    work = np.concatenate([[0.0], np.cumsum(0.5 * (power[1:] + power[:-1]) * np.diff(sim.time_s))])
    assert np.ptp(sim.energy_J) > 1.0  # not conserved …
    assert np.max(np.abs(sim.energy_J - sim.energy_J[0] - work)) < 1e-4  # … but accounted for


@pytest.mark.parametrize(
    "name, omega0", [("model1", NATURAL_OMEGA0_MODEL1_RAD_S), ("model2", NATURAL_OMEGA0_MODEL2_RAD_S)]
)
def test_published_initial_velocity_is_the_root_for_natural_cadence(name, omega0):
    model = build(name)
    assert initial_velocity_for_cadence(model, NATURAL_THETA0_RAD, NATURAL_STEP_S) == pytest.approx(
        omega0, abs=1e-5
    )
    sim = simulate_model(model)
    assert sim.theta_rad[-1, 0] == pytest.approx(-NATURAL_THETA0_RAD, abs=1e-4)
