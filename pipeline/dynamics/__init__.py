"""Planar rigid-chain dynamics (thesis Chapters 3–5): models as data, algorithms as free functions.

Table of contents (docs/dynamics.md has the conventions and the checks):
    chain_model       Segment, Chain (constant description; conventions of the contract)
    open_chain        mass_matrix, bias, forward_dynamics (B θ̈ = C, thesis §4.3.2 re-derived)
    closed_chain      ClosedLoop, make_loop, close_loop, forward_dynamics_closed (§5.2, multipliers)
    foot_constraint   Hold, flat_foot, flat_toe_at_far_end, upright_by_joint, cop_offset_m (§4.4.2)
    moment_splines    MomentSchedule.from_nodes (not-a-knot, as MATLAB spline; §4.5.1)
    integrators       compiled fixed-step RK4 / thesis Taylor (Eqs 3.37–3.39) with located events
    simulation        simulate(...) -> Simulation, Status, AngleEvent, Event
    phases            Phase, simulate_phases (a run whose holds and closure switch at events)
    chain_kinematics  joint/CM positions, velocities, accelerations (Eqs 4.2–4.5, 4.18, 4.20)
    grf               ground_reaction_N (Eqs 4.17–4.20), decompose (§3.4.3, §3.7)
    inverse_dynamics  joint_moments_Nm (Newton–Euler, §3.5)
    energy            kinetic/potential/total energy, joint power
    plain_reference   the same equations in plain NumPy for solve_ivp (benchmark baseline)
    symbolic_chain    the same equations generic over floats / CasADi symbols (the fit's transcription)
"""

from gaitlab.pipeline.dynamics.kernel_cache import invalidate_stale_cache as _invalidate_stale_cache

_invalidate_stale_cache()
