"""Where a mission starts: the base pose and joint angles a MissionSpec gives, checked against
the robot (the planner resolves them once into the Plan; everything after reads the Plan)."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from services.messages import MissionError, MissionSpec, Pose, StartState, matrix_to_quaternion
from services.robot import Robot


def initial_joints(spec: MissionSpec, robot: Robot) -> np.ndarray:
    """The spec's initial joint angles (rad), with an error naming the field when they do
    not fit the robot."""
    theta = np.array(spec.initial.joints_rad(), float)
    field = "initial.joints" if spec.initial.joints is not None else "initial.joints_deg"
    if len(theta) != robot.n:
        raise MissionError(f"{field}: robot {robot.name!r} has {robot.n} joints "
                           f"({', '.join(robot.joint_names)}), got {len(theta)} values")
    out = (theta < robot.lower) | (theta > robot.upper)
    if out.any():
        j = int(np.argmax(out))
        raise MissionError(f"{field}[{j}]: {math.degrees(theta[j]):.2f} deg is outside "
                           f"the limits of {robot.joint_names[j]}")
    return theta


def initial_base(spec: MissionSpec) -> pin.SE3:
    return pin.SE3(spec.initial.base.matrix(), np.array(spec.initial.base.position, float))


def start_state(spec: MissionSpec, robot: Robot) -> StartState:
    base = initial_base(spec)
    return StartState(base=Pose(position=base.translation.tolist(),
                                quaternion=matrix_to_quaternion(base.rotation)),
                      joints=initial_joints(spec, robot).tolist())


def start_configuration(start: StartState) -> tuple[pin.SE3, np.ndarray]:
    """The start state as Pinocchio objects: (base pose, joint angles)."""
    x, y, z, w = start.base.quaternion
    rot = pin.Quaternion(w, x, y, z).toRotationMatrix()
    return pin.SE3(rot, np.array(start.base.position, float)), np.array(start.joints, float)
