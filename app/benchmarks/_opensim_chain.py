"""The engine's planar chain as an OpenSim model, for `gaitlab bench dynamics` only (PyPI `opensim`,
the `bench` extra; never a runtime dependency).

Each segment is a Body whose frame sits at its distal joint with its y axis along u(θ) (distal →
proximal), so a body rotated by θ about z has the contract's angle θ; its CM is at (−e, d, 0) in that
frame (n(θ) = −x). Bodies are joined by PinJoints about z at (0, l, 0) of the previous body; the first
is pinned to ground at the origin. OpenSim's coordinates are relative angles q_i = θ_i − θ_{i−1}.
Joint moment M_j (contract, Eq. 3.13: −M_j on segment j, +M_j on segment j−1) is a CoordinateActuator
on q_j with control −M_j (the actuator pushes the child +, the parent −), prescribed by a
SimmSpline (cubic) through the engine's not-a-knot spline sampled every `sample_s` (interpolation
error ~1e-9 N·m, far below the accuracies compared).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import opensim as osim  # the `bench` extra: dynamics.py imports this module only when it is installed

from gaitlab.pipeline.dynamics.chain_model import Chain
from gaitlab.pipeline.dynamics.moment_splines import MomentSchedule


def build_model(
    chain: Chain, schedule: MomentSchedule | None, duration_s: float, sample_s: float = 2e-3
) -> tuple[Any, list[Any]]:  # opensim's Model and its PinJoints (opensim has no stubs)
    osim.Logger.setLevelString("error")
    model = osim.Model()
    model.setName("gaitlab_chain")
    model.setGravity(osim.Vec3(0.0, -chain.gravity_m_s2, 0.0))
    parent = model.getGround()
    bodies, joints = [], []
    for i, seg in enumerate(chain.segments):
        inertia = max(seg.I_kgm2, 1e-9)
        body = osim.Body(
            seg.name,
            max(seg.m_kg, 1e-9),
            osim.Vec3(-seg.e_m, seg.d_m, 0.0),
            osim.Inertia(inertia, inertia, inertia),
        )
        offset = osim.Vec3(0.0, 0.0, 0.0) if i == 0 else osim.Vec3(0.0, chain.segments[i - 1].l_m, 0.0)
        joint = osim.PinJoint(
            f"joint{i + 1}",
            parent,
            offset,
            osim.Vec3(0.0, 0.0, 0.0),
            body,
            osim.Vec3(0.0, 0.0, 0.0),
            osim.Vec3(0.0, 0.0, 0.0),
        )
        model.addBody(body)
        model.addJoint(joint)
        bodies.append(body)
        joints.append(joint)
        parent = body
    if schedule is not None:
        controller = osim.PrescribedController()
        times = np.arange(0.0, duration_s + 2 * sample_s, sample_s)
        values = schedule(times)  # (k, n) M_1 … M_n
        for i, joint in enumerate(joints):
            actuator = osim.CoordinateActuator(joint.upd_coordinates(0).getName())
            actuator.setName(f"M{i + 1}")
            actuator.setOptimalForce(1.0)
            actuator.setMinControl(-1e6)
            actuator.setMaxControl(1e6)
            model.addForce(actuator)
            controller.addActuator(actuator)
            function = osim.SimmSpline()
            for t, value in zip(times, values[:, i], strict=True):
                function.addPoint(float(t), float(-value))
            controller.prescribeControlForActuator(f"M{i + 1}", function)
        model.addController(controller)
    model.finalizeConnections()
    return model, joints


def simulate(
    chain: Chain,
    schedule: MomentSchedule | None,
    theta0: np.ndarray,
    omega0: np.ndarray,
    duration_s: float,
    accuracy: float,
    model_and_joints: tuple[Any, list[Any]] | None = None,
    held: tuple[int, ...] = (),
) -> tuple[np.ndarray, float, float]:
    """Final absolute angles θ (n,), wall and CPU time (s) of the Manager's initialise + integrate.

    `held`: joints whose coordinate is locked (the first one = the engine's flat-foot hold)."""
    model, joints = model_and_joints or build_model(chain, schedule, duration_s)
    state = model.initSystem()
    relative = np.diff(np.concatenate([[0.0], theta0]))
    relative_speed = np.diff(np.concatenate([[0.0], omega0]))
    for joint, q, u in zip(joints, relative, relative_speed, strict=True):
        coordinate = joint.upd_coordinates(0)
        coordinate.setValue(state, float(q), False)
        coordinate.setSpeedValue(state, float(u))
    for index in held:
        joints[index].upd_coordinates(0).setLocked(state, True)
    model.realizePosition(state)
    start, start_cpu = time.perf_counter(), time.process_time()
    manager = osim.Manager(model)
    manager.setIntegratorAccuracy(accuracy)
    state.setTime(0.0)
    manager.initialize(state)
    final = manager.integrate(duration_s)
    elapsed, elapsed_cpu = time.perf_counter() - start, time.process_time() - start_cpu
    q = np.array([joint.get_coordinates(0).getValue(final) for joint in joints])
    return np.cumsum(q), elapsed, elapsed_cpu
