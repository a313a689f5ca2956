"""The collision tests' builders: a two-link robot's URDF (a carrier and one arm, any shapes)
and a mission's states flown without a check."""

from __future__ import annotations

from services.kinematics import Simulation
from services.messages import MissionSpec, RobotState
from services.planner import build_plan
from services.robot import Robot

INERTIAL = ('<inertial><mass value="{m}"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" '
            'izz="1"/></inertial>')


def duo_urdf(base_geom: str, arm_geom: str, joint_xyz: tuple[float, float, float],
             arm_rpy: tuple[float, float, float] = (0, 0, 0)) -> str:
    x, y, z = joint_xyz
    r, p, yaw = arm_rpy
    return f"""<?xml version="1.0"?>
<robot name="duo">
  <link name="base">{INERTIAL.format(m=100)}
    <collision name="base_body"><geometry>{base_geom}</geometry></collision></link>
  <link name="arm">{INERTIAL.format(m=1)}
    <collision name="arm_tip"><origin xyz="0 0 0" rpy="{r} {p} {yaw}"/>
      <geometry>{arm_geom}</geometry></collision>
  </link>
  <link name="probe"/>
  <joint name="j" type="revolute"><parent link="base"/><child link="arm"/>
    <origin xyz="{x} {y} {z}" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3.14" upper="3.14" velocity="1" effort="1"/></joint>
  <joint name="probe_mount" type="fixed"><parent link="arm"/><child link="probe"/></joint>
</robot>
"""


BOX1 = '<box size="1 1 1"/>'  # the base: faces at ±0.5


def flown(spec: MissionSpec, robot: Robot) -> list[RobotState]:
    return list(Simulation(build_plan(spec, robot), robot).states())
