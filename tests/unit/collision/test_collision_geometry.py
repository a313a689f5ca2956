"""The collision core against distances worked out by hand: box-box (apart, turned, overlapping),
capsule-box, sphere-capsule, a target placed by the mission, and the carrier's free-flyer pose.

Each case is a two-body robot written as a URDF: a base (the "carrier") and one link on a
revolute joint about z whose origin sits at the link shape's centre, so the joint angle turns
the shape in place. urdfdom has no <capsule>, so capsule cases load a cylinder of the same
name and swap in coal's Capsule; everything else is the code path the missions use.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import coal
import numpy as np
import pinocchio as pin
import pytest

from services.collision import CollisionWorld
from services.collision.checker import ClearanceChecker
from services.messages import PoseInput, RobotState, TargetSpec
from services.robot import Robot, load_robot
from tests.support.collision import BOX1, INERTIAL, duo_urdf


def duo(tmp_path: Path, name: str, *args, **kw) -> Robot:
    p = tmp_path / f"{name}.urdf"
    p.write_text(duo_urdf(*args, **kw))
    return load_robot(p)


def with_shape(robot: Robot, index: int, shape: coal.CollisionGeometry) -> Robot:
    """The robot with geometry object `index` replaced by `shape` (same name, frame, pose)."""
    gm = pin.GeometryModel()
    for i, g in enumerate(robot.collision.geometryObjects):
        gm.addGeometryObject(pin.GeometryObject(g.name, g.parentJoint, g.parentFrame, g.placement,
                                                shape if i == index else g.geometry))
    return replace(robot, collision=gm)


def at(robot: Robot, angle: float = 0.0, base: pin.SE3 | None = None) -> np.ndarray:
    return robot.configuration(base or pin.SE3.Identity(), np.array([angle]))


def only_pair(world: CollisionWorld, q: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    assert world.n_pairs == 1
    d = world.distances(q)
    pa, pb = world.witness(0)
    return float(d[0]), np.array(pa), np.array(pb)


def test_two_boxes_face_to_face(tmp_path):
    robot = duo(tmp_path, "bb", BOX1, '<box size="0.5 0.5 0.5"/>', (2.0, 0.0, 0.0))
    world = CollisionWorld(robot)
    assert world.names == [("arm", "carrier")]  # a: the moving link, b: what it may hit
    d, pa, pb = only_pair(world, at(robot))
    assert d == pytest.approx(2.0 - 0.5 - 0.25, abs=1e-9)
    assert pa[0] == pytest.approx(1.75, abs=1e-9)  # on the arm's box
    assert pb[0] == pytest.approx(0.5, abs=1e-9)  # on the base's +x face
    assert np.linalg.norm(pa - pb) == pytest.approx(d, abs=1e-9)


def test_two_boxes_turned_45_degrees_edge_first(tmp_path):
    robot = duo(tmp_path, "bb45", BOX1, '<box size="0.5 0.5 0.5"/>', (2.0, 0.0, 0.0))
    world = CollisionWorld(robot)
    d, pa, pb = only_pair(world, at(robot, math.pi / 4))
    # The arm box's vertical edge points at the base: half its diagonal, 0.25·√2, from its centre.
    assert d == pytest.approx(2.0 - 0.5 - 0.25 * math.sqrt(2), abs=1e-9)
    assert pa[:2] == pytest.approx([2.0 - 0.25 * math.sqrt(2), 0.0], abs=1e-9)
    assert pb[:2] == pytest.approx([0.5, 0.0], abs=1e-9)


def test_overlapping_boxes_give_the_penetration_depth(tmp_path):
    robot = duo(tmp_path, "bbin", BOX1, '<box size="0.5 0.5 0.5"/>', (0.6, 0.0, 0.0))
    d, pa, pb = only_pair(CollisionWorld(robot), at(robot))
    assert d == pytest.approx(-(0.5 + 0.25 - 0.6), abs=1e-6)  # 15 cm deep
    # Witness points: the deepest points, each inside the other body, along x.
    assert pa[0] == pytest.approx(0.35, abs=1e-6) and pb[0] == pytest.approx(0.5, abs=1e-6)


def test_capsule_beside_a_box(tmp_path):
    robot = duo(tmp_path, "cb", BOX1, '<cylinder radius="0.1" length="1"/>', (2.0, 0.0, 0.0))
    robot = with_shape(robot, 1, coal.Capsule(0.1, 1.0))  # radius, full length of its segment
    d, pa, pb = only_pair(CollisionWorld(robot), at(robot))
    assert d == pytest.approx(2.0 - 0.1 - 0.5, abs=1e-9)  # side of the capsule to the face
    assert pa[0] == pytest.approx(1.9, abs=1e-9) and pb[0] == pytest.approx(0.5, abs=1e-9)


def test_capsule_end_on_to_a_box(tmp_path):
    # The capsule lies along x (pitched 90°): its rounded end, 0.5 + 0.1 from its centre, leads.
    robot = duo(tmp_path, "cbx", BOX1, '<cylinder radius="0.1" length="1"/>', (2.0, 0.0, 0.0),
                arm_rpy=(0.0, math.pi / 2, 0.0))
    robot = with_shape(robot, 1, coal.Capsule(0.1, 1.0))
    d, pa, pb = only_pair(CollisionWorld(robot), at(robot))
    assert d == pytest.approx(2.0 - 0.6 - 0.5, abs=1e-9)
    assert pa == pytest.approx([1.4, 0.0, 0.0], abs=1e-9)
    assert pb == pytest.approx([0.5, 0.0, 0.0], abs=1e-9)


def test_sphere_off_the_end_of_a_capsule(tmp_path):
    # Base: capsule along z, segment z in [-0.5, 0.5], radius 0.1. Arm: sphere r = 0.2 at
    # (1, 0, 0.7): nearest segment point (0, 0, 0.5), so d = |(1, 0, 0.2)| - 0.3.
    robot = duo(tmp_path, "sc", '<cylinder radius="0.1" length="1"/>', '<sphere radius="0.2"/>',
                (1.0, 0.0, 0.7))
    robot = with_shape(robot, 0, coal.Capsule(0.1, 1.0))
    d, pa, pb = only_pair(CollisionWorld(robot), at(robot))
    u = np.array([1.0, 0.0, 0.2]) / math.hypot(1.0, 0.2)
    assert d == pytest.approx(math.hypot(1.0, 0.2) - 0.3, abs=1e-9)
    assert pb == pytest.approx(np.array([0.0, 0.0, 0.5]) + 0.1 * u, abs=1e-7)  # on the capsule
    assert pa == pytest.approx(np.array([1.0, 0.0, 0.7]) - 0.2 * u, abs=1e-7)  # on the sphere


def state(robot: Robot, base: pin.SE3, q: list[float], t: float = 0.0) -> RobotState:
    pose = {"position": base.translation.tolist(),
            "quaternion": pin.Quaternion(base.rotation).coeffs().tolist()}  # x, y, z, w
    zero6 = [0.0] * 6
    return RobotState(mission_id="m", seq=0, t=t, base=pose, base_twist=zero6, q=q,
                      dq=[0.0] * len(q), ee=pose, ee_ref=pose, err_pos=0.0, err_rot=0.0,
                      momentum=zero6, com=[0.0, 0.0, 0.0], sigma_min=1.0)


def test_the_carriers_pose_moves_everything_rigidly(tmp_path):
    """A RobotState's base pose (quaternion x, y, z, w) places both bodies: the distance is the
    same, the witness points move with the base."""
    robot = duo(tmp_path, "bbm", BOX1, '<box size="0.5 0.5 0.5"/>', (2.0, 0.0, 0.0))
    checker = ClearanceChecker(CollisionWorld(robot), "m", 0.05)
    base = pin.SE3(pin.rpy.rpyToMatrix(0.3, -1.1, 2.0), np.array([5.0, -3.0, 2.0]))
    c = checker.check(state(robot, base, [math.pi / 4]))
    assert c.min_distance == pytest.approx(2.0 - 0.5 - 0.25 * math.sqrt(2), abs=1e-9)
    local_a = base.actInv(np.array(c.closest.point_a))
    assert local_a[:2] == pytest.approx([2.0 - 0.25 * math.sqrt(2), 0.0], abs=1e-9)
    assert not c.in_collision and not c.below_margin


TARGET_URDF = f"""<?xml version="1.0"?>
<robot name="slab">
  <link name="slab">{INERTIAL.format(m=500)}
    <collision name="slab_plate"><geometry><box size="2 2 0.2"/></geometry></collision>
    <collision name="slab_knob"><origin xyz="0 0 0.3"/><geometry><sphere radius="0.2"/></geometry></collision>
  </link>
</robot>
"""


def test_target_placed_at_the_missions_pose(tmp_path):
    robot = duo(tmp_path, "bt", BOX1, '<sphere radius="0.1"/>', (2.0, 0.0, 0.0))
    urdf = tmp_path / "slab.urdf"
    urdf.write_text(TARGET_URDF)
    # The slab turned upside down (roll 180°) 1 m below the arm's sphere: its knob, now under
    # the plate, is out of reach; the plate's face (0.1 thick each side) is the nearest.
    target = TargetSpec(model=str(urdf), pose=PoseInput(position=[2.0, 0.0, -1.0], rpy_deg=[180, 0, 0]))
    world = CollisionWorld(robot, target)
    assert [s.name for s in world.shapes] == ["carrier", "arm", "target/plate", "target/knob"]
    names = world.names
    assert set(names) == {("arm", "carrier"), ("carrier", "target/plate"), ("carrier", "target/knob"),
                          ("arm", "target/plate"), ("arm", "target/knob")}
    d = dict(zip(names, world.distances(at(robot)), strict=True))
    assert d[("arm", "target/plate")] == pytest.approx(1.0 - 0.1 - 0.1, abs=1e-9)
    assert d[("arm", "target/knob")] == pytest.approx(1.3 - 0.2 - 0.1, abs=1e-9)
    # The carrier box's edge (x = 0.5, z = -0.5) to the plate's edge (x = 1, z = -0.9).
    assert d[("carrier", "target/plate")] == pytest.approx(math.hypot(0.5, 0.4), abs=1e-9)
