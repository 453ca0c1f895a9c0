"""Where a ladder phase touches the ground, its event functions, forces and energy.

Every ladder model is ONE chain from model joint 0 at the origin (0, 0) on the floor (the stance
pivot; the lead heel in double support). A phase moves a contiguous run of its segments; the
segments before the run are stationary (the flat lead foot), so the run's first joint is a fixed
point (`origin_m`); a closed phase pins the run's far end where it was when the phase began
(`target_m`). Forces (thesis Eqs 4.17–4.20): the total GRF is Σ m_i (a_i + g ŷ) over all segments;
in double support the trailing contact carries λ, the closure force, and the lead contact the rest
(§5.2.4). The COP of a foot held flat by the ground moment M_0 lies at x_pivot − M_0 / GRF_y (§4.4.2).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gaitlab.pipeline.dynamics import chain_kinematics as kin
from gaitlab.pipeline.models.description import LadderModel, Phase
from gaitlab.pipeline.models.phase_dynamics import PhaseState


@dataclass(frozen=True)
class PhaseGeometry:
    origin_m: np.ndarray  # (2,) the run's first joint (fixed)
    target_m: np.ndarray  # (2,) the pinned far end (closed phases), else NaN
    far_joint: int  # model joint index of the run's far end

    @classmethod
    def at_start(cls, model: LadderModel, phase: Phase, theta: np.ndarray) -> "PhaseGeometry":
        joints = kin.joint_positions_m(model.chain, theta)[0]
        first, last = phase.segments[0], phase.segments[-1] + 1
        target = joints[last] if phase.closed else np.full(2, np.nan)
        return cls(joints[first].copy(), target.copy(), last)


def enter_phase(model: LadderModel, phase: Phase, theta: np.ndarray, omega: np.ndarray):
    """State mapping at a phase switch: segments that stop moving stop (the lead foot landing flat
    is a plastic impact; the model's own hook adjusts angles and velocities, see double_support)."""
    theta, omega = theta.copy(), omega.copy()
    still = np.setdiff1d(np.arange(model.n), phase.segments)
    omega[still] = 0.0
    hook = model.extras.get("enter_phase_hook")
    if hook is not None:
        theta, omega = hook(model, phase, theta, omega)
    return theta, omega


def ground_forces(model: LadderModel, phase: Phase, geometry: PhaseGeometry, theta, s: PhaseState):
    """Total GRF (2,), per-contact forces {name: (2,)} (two contacts) and the COP from the pivot (m)."""
    masses = model.chain.arrays().m_kg
    total = s.momentum_rate_N + np.array([0.0, model.chain.gravity_m_s2 * float(np.sum(masses))])
    contacts = {}
    if phase.closed:
        contacts = {"trail": s.end_force_N.copy(), "lead": total - s.end_force_N}
    cop = np.nan
    ground_holds = [k for k, h in enumerate(phase.holds) if h.joint == 0]
    if not phase.closed and phase.segments[0] == 0:
        cop = 0.0  # a point contact at the pivot
        if ground_holds and abs(total[1]) > 1e-9:
            cop = -float(s.hold_Nm[ground_holds[0]]) / float(total[1])
    return total, contacts, cop


def toe_tip_moment_Nm(model: LadderModel, geometry: PhaseGeometry, theta, s: PhaseState) -> float:
    """The ground's moment on a flat massless toe about its tip (double support, §5.3): the toe is in
    equilibrium under −M_met, the force −λ from the foot at the MET and the ground (λ at the tip + this
    moment): M_tip = M_met + (r_met − r_tip) × λ. It is negative while the COP lies behind the tip."""
    toe_length = float(model.extras["toe_length_m"])
    met_joint = int(model.extras["met_joint"])
    lam = s.end_force_N
    r = np.array([-toe_length, 0.0])  # the toe lies flat, tip ahead of the MET
    return float(s.moments_Nm[met_joint] + r[0] * lam[1] - r[1] * lam[0])


def event_values(model: LadderModel, phase: Phase, geometry: PhaseGeometry, theta, s: PhaseState) -> dict:
    """Event functions of the phase, each positive while nothing happens; an event fires at a
    crossing from > 0 to ≤ 0."""
    values: dict[str, float] = {}
    for k, hold in enumerate(phase.holds):
        if hold.release_event:
            values[hold.release_event] = float(s.hold_Nm[k])
    grf_y = float(s.momentum_rate_N[1] + model.chain.gravity_m_s2 * float(np.sum(model.chain.arrays().m_kg)))
    if phase.closed:
        values["trail_toe_off"] = float(s.end_force_N[1])
        values["left_ground"] = grf_y - float(s.end_force_N[1])
    else:
        values["left_ground"] = grf_y
    if phase.end_event == "lead_foot_flat":
        values["lead_foot_flat"] = float(theta[0] - model.extras["lead_foot_flat_rad"])
    if phase.end_event == "trail_toe_rise":
        values["trail_toe_rise"] = -toe_tip_moment_Nm(model, geometry, theta, s)
    return values


def energy_J(model: LadderModel, phase: Phase, geometry: PhaseGeometry, theta, omega) -> float:
    """Kinetic + potential energy of the whole model (stationary segments contribute m·g·y)."""
    arrays = model.chain.arrays()
    cm = kin.cm_positions_m(model.chain, theta)[0]
    v = kin.cm_velocities_m_s(model.chain, theta, omega)[0]
    kinetic = 0.5 * float(np.sum(arrays.m_kg * np.sum(v**2, axis=1)) + np.sum(arrays.I_kgm2 * omega**2))
    return kinetic + model.chain.gravity_m_s2 * float(np.sum(arrays.m_kg * cm[:, 1]))
