"""Experimental leg inverse dynamics (`gaitlab.pipeline.kinetics.leg_inverse_dynamics`, `gaitlab.pipeline.kinetics.window_moments`):
against the engine's Newton–Euler (`gaitlab.pipeline.dynamics.inverse_dynamics`), against an engine
simulation with known moments carried through the whole trial pipeline, and the low-pass filter."""

from __future__ import annotations

import numpy as np
import pytest

from gaitlab.pipeline.body.anthropometry import segment_parameters
from gaitlab.pipeline.dynamics.chain_kinematics import cm_accelerations_m_s2, joint_positions_m
from gaitlab.pipeline.dynamics.chain_model import Chain
from gaitlab.pipeline.dynamics.inverse_dynamics import joint_moments_Nm
from gaitlab.pipeline.errors import GaitlabError
from gaitlab.pipeline.kinetics.leg_inverse_dynamics import (
    SEGMENTS,
    LegKinematics,
    leg_kinematics,
    leg_moments_Nm,
    lowpass,
)

HEIGHT_M, MASS_KG = 1.75, 70.0
LENGTHS_M = {"foot": 0.15, "tibia": 0.43, "femur": 0.42}


def _leg_motion(rate_hz: float, duration_s: float = 0.6):
    """A smooth foot–tibia–femur(–HAT) motion: θ, ω, α (k, 4) analytic, and the engine chain."""
    seg = segment_parameters(HEIGHT_M, MASS_KG, LENGTHS_M)
    chain = Chain(tuple(seg[n] for n in ("foot", "tibia", "femur", "hat")))
    t = np.arange(0.0, duration_s, 1.0 / rate_hz)[:, None]
    mean, amp = np.radians([60.0, -10.0, 10.0, 0.0]), np.radians([25.0, 20.0, 25.0, 3.0])
    freq, phase = np.array([1.1, 1.7, 0.9, 2.0]), np.array([0.3, 1.0, -0.5, 0.2])
    w = 2 * np.pi * freq
    theta = mean + amp * np.sin(w * t + phase)
    omega = amp * w * np.cos(w * t + phase)
    alpha = -amp * w**2 * np.sin(w * t + phase)
    grf = np.column_stack([80 * np.sin(5 * t[:, 0]), 700 + 100 * np.cos(3 * t[:, 0])])
    return chain, seg, t[:, 0], theta, omega, alpha, grf


def test_equals_the_engine_newton_euler_bottom_up():
    chain, seg, t, theta, omega, alpha, grf = _leg_motion(200.0)
    joints = joint_positions_m(chain, theta)
    cop = joints[:, 0] + np.column_stack([0.05 + 0.1 * t, -0.02 * np.ones_like(t)])
    engine = joint_moments_Nm(chain, theta, omega, alpha, grf, cop)  # (k, 4): M_1 … M_4
    kin = LegKinematics(joints[:, :4], cm_accelerations_m_s2(chain, theta, omega, alpha)[:, :3], alpha[:, :3])
    mine = leg_moments_Nm(kin, tuple(seg[n] for n in SEGMENTS), grf, cop)
    np.testing.assert_allclose(mine, engine[:, 1:4], rtol=1e-10, atol=1e-9)
    assert np.abs(engine[:, 1:4]).max() > 50.0  # not a trivial case


def test_differentiated_positions_give_the_engine_moments():
    """Positions only (as from markers), differentiated numerically at 500 Hz, no filter."""
    chain, seg, _, theta, omega, alpha, grf = _leg_motion(500.0)
    joints = joint_positions_m(chain, theta)
    cop = joints[:, 0] + np.array([0.08, 0.0])
    engine = joint_moments_Nm(chain, theta, omega, alpha, grf, cop)[:, 1:4]
    segments = tuple(seg[n] for n in SEGMENTS)
    mine = leg_moments_Nm(leg_kinematics(joints[:, :4], 500.0, segments), segments, grf, cop)
    inner = slice(2, -2)  # one-sided ends
    err = np.abs(mine[inner] - engine[inner]).max(axis=0) / np.abs(engine[inner]).max(axis=0)
    assert err.max() < 1e-3, err


def test_swing_leg_from_zero_grf_equals_the_top_down_engine():
    """Zero GRF (swing): bottom-up from nothing = the engine's top-down along the leg pinned at the
    hip (femur, tibia, foot reversed: d → l − d, θ → θ + π), whose free end is the MET. The
    reversed chain's M_j turns the PROXIMAL segment anticlockwise, so it is minus ours."""
    from dataclasses import replace

    _, seg, t, theta, omega, alpha, _ = _leg_motion(200.0)
    legs = [replace(seg[n], d_m=seg[n].l_m - seg[n].d_m) for n in ("femur", "tibia", "foot")]
    reversed_chain = Chain(tuple(legs))
    order = [2, 1, 0]
    th_r, om_r, al_r = theta[:, order] + np.pi, omega[:, order], alpha[:, order]
    top_down = joint_moments_Nm(reversed_chain, th_r, om_r, al_r)  # hip, knee, ankle
    joints = joint_positions_m(reversed_chain, th_r)[:, ::-1]  # MET, ankle, knee, hip
    acc = cm_accelerations_m_s2(reversed_chain, th_r, om_r, al_r)[:, ::-1]
    segments = tuple(seg[n] for n in SEGMENTS)
    mine = leg_moments_Nm(
        LegKinematics(joints, acc, alpha[:, :3]), segments, np.zeros((t.size, 2)), joints[:, 0]
    )
    np.testing.assert_allclose(mine, -top_down[:, ::-1], rtol=1e-9, atol=1e-9)
    assert np.abs(mine).max() > 5.0


def test_lowpass_keeps_gait_frequencies_and_gaps():
    rate = 100.0
    t = np.arange(0, 3, 1 / rate)
    slow, fast = np.sin(2 * np.pi * 1.0 * t), 0.5 * np.sin(2 * np.pi * 25.0 * t)
    values = np.column_stack([slow + fast, slow])
    values[140:150, 0] = np.nan
    out = lowpass(values, rate, 6.0)
    assert np.isnan(out[140:150, 0]).all() and np.isfinite(out[:140]).all()
    middle = slice(30, 120)
    assert np.abs(out[middle, 0] - slow[middle]).max() < 0.02  # 25 Hz removed, 1 Hz kept
    assert np.abs(out[middle, 1] - slow[middle]).max() < 0.01
    np.testing.assert_array_equal(lowpass(values, rate, None), values)
    with pytest.raises(GaitlabError, match="cut-off"):
        lowpass(values, rate, 60.0)


def test_bad_shapes_are_gaitlab_errors():
    chain, seg, _, theta, _, _, grf = _leg_motion(100.0)
    segments = tuple(seg[n] for n in SEGMENTS)
    with pytest.raises(GaitlabError, match="leg points"):
        leg_kinematics(np.zeros((10, 3, 2)), 100.0, segments)
    kin = leg_kinematics(joint_positions_m(chain, theta)[:, :4], 100.0, segments)
    with pytest.raises(GaitlabError, match="GRF and COP"):
        leg_moments_Nm(kin, segments, grf[:-1], grf)


def test_a_marker_gap_does_not_spread_past_itself():
    """A gap early in the trial leaves the moments after it as they are without the gap (np.unwrap
    alone turned every later sample NaN: cohort-dev HC040A had no moments at all)."""
    chain, seg, _, theta, _, _, grf = _leg_motion(500.0)
    joints = joint_positions_m(chain, theta)[:, :4]
    cop = joints[:, 0] + np.array([0.08, 0.0])
    segments = tuple(seg[n] for n in SEGMENTS)
    whole = leg_moments_Nm(leg_kinematics(joints, 500.0, segments), segments, grf, cop)
    gapped = joints.copy()
    gapped[20:30, 2] = np.nan  # the knee lost for 10 samples
    moments = leg_moments_Nm(leg_kinematics(gapped, 500.0, segments), segments, grf, cop)
    after = slice(40, -2)
    assert np.isfinite(moments[after]).all()
    np.testing.assert_allclose(moments[after], whole[after], rtol=1e-9, atol=1e-9)
    assert np.isnan(moments[25]).any()  # the gap itself stays unknown
