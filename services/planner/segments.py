"""The segment kinds of a mission's trajectory, one class each, behind one small contract.

A kind turns one segment of a MissionSpec into its PlannedSegment, given where the probe (and,
while only joint paths have run, the joints) is when the segment starts. The planner looks the
kind up by the segment's `type`; evaluating the planned segment is services.planner.reference's
(one part class per planned type). A new kind is a spec model, a class here (and a part there
if it plans to a new planned type).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import pinocchio as pin

from services.floating import FreeFloating, integrate_joint_path
from services.messages import (
    ApproachSegment,
    CircleSegment,
    HoldSegment,
    JointsSegment,
    LineSegment,
    MissionError,
    MissionSpec,
    PlannedCircle,
    PlannedHold,
    PlannedJoints,
    PlannedLine,
    Pose,
    matrix_to_quaternion,
)
from services.robot import Robot

QUINTIC_PEAK_RATE = 1.875  # max ds/dτ of the quintic: peak speed = 1.875 · distance / T


class PlanningError(MissionError):
    """A mission that cannot be planned. `reason` is a MissionEvent failure reason."""

    def __init__(self, reason: str, detail: str) -> None:
        super().__init__(detail, reason)


def pose(p: np.ndarray, r: np.ndarray) -> Pose:
    return Pose(position=[float(v) for v in p], quaternion=matrix_to_quaternion(r))


@dataclass
class Cursor:
    """Where the probe is when a segment starts: time, position, orientation, the base pose,
    and the joints while they are known (only joint paths and holds have run)."""

    t: float
    p: np.ndarray
    r: np.ndarray
    base: pin.SE3
    joints: np.ndarray | None
    ff: FreeFloating
    robot: Robot
    dt: float  # control step
    spec: MissionSpec | None = None  # the mission (its target and safety clearance)


class SegmentKind(Protocol):
    def plan(self, seg, at: Cursor, where: str, following: object | None):  # -> PlannedSegment
        """The planned segment, starting at `at` (which it moves to the segment's end).
        `where` names the segment in errors; `following` is the next spec segment."""
        ...


def circle_start(seg: CircleSegment) -> np.ndarray:
    return np.array(seg.frame.position, float) + seg.frame.matrix() @ np.array([seg.radius, 0, 0])


class Approach:
    """From wherever the probe is to the start of the next circle: a straight line, or with
    `minimise: base-rotation` the joint path that turns the carrier least (still_approach)."""

    def plan(self, seg: ApproachSegment, at: Cursor, where: str, following: object | None):
        if not isinstance(following, CircleSegment):
            raise PlanningError("invalid", f"{where}: an approach must be followed by a circle")
        goal = circle_start(following)
        dist = float(np.linalg.norm(goal - at.p))
        duration = seg.duration or max(1.0, QUINTIC_PEAK_RATE * dist / seg.max_speed)
        if seg.minimise == "base-rotation":
            return still_approach(at, where, goal, duration)
        # Snap the duration to the control grid so segment boundaries fall on steps.
        duration = max(1, round(duration / at.dt)) * at.dt
        planned = PlannedLine(type="line", t0=at.t, duration=duration, start=pose(at.p, at.r),
                              end=pose(goal, at.r), label="approach")
        at.p, at.joints = goal, None
        return planned


def still_approach(at: Cursor, where: str, goal: np.ndarray, duration: float) -> PlannedJoints:
    """The drift-minimising approach (services.planner.still) as a joint path of `duration`
    (its pieces snapped to the control grid), ending with the probe on `goal`, its orientation
    held, and the base where the path leaves it."""
    from .still import VIA_POINTS, NoStillPath, StillApproachProblem, plan_still_approach

    if at.joints is None:
        raise PlanningError("invalid", f"{where}: minimise needs the joints where the approach "
                            "starts: put it first, or after joint paths and holds")
    pieces = VIA_POINTS + 1
    step = max(1, round(duration / pieces / at.dt)) * at.dt
    world, margin = _collision_world(at)
    problem = StillApproachProblem(robot=at.robot, ff=at.ff, base=at.base, theta0=at.joints,
                                   goal_p=goal, goal_r=at.r, step=step, world=world, margin=margin)
    try:
        found = plan_still_approach(problem)
    except NoStillPath as err:
        raise PlanningError(err.reason, f"{where}: minimise base-rotation: {err}") from None
    planned = PlannedJoints(type="joints", t0=at.t, duration=step * pieces,
                            waypoints=[w.tolist() for w in found.waypoints], step=step,
                            label="approach")
    at.base, at.p, at.r = found.base_end, found.probe_p, found.probe_r
    at.joints = found.waypoints[-1].copy()
    return planned


def _collision_world(at: Cursor):
    """(the mission's collision world or None, its safety clearance): what the collision
    check will hold the flight to (services.collision.checker_for)."""
    from services.collision import checker_for

    if at.spec is None:
        return None, 0.0
    checker = checker_for(at.spec, at.robot)
    return (None if checker is None else checker.world), at.spec.safety_clearance


class Line:
    def plan(self, seg: LineSegment, at: Cursor, where: str, following: object | None):
        p1, r1 = np.array(seg.to.position, float), seg.to.matrix()
        planned = PlannedLine(type="line", t0=at.t, duration=seg.duration, start=pose(at.p, at.r),
                              end=pose(p1, r1))
        at.p, at.r, at.joints = p1, r1, None
        return planned


class Circle:
    def plan(self, seg: CircleSegment, at: Cursor, where: str, following: object | None):
        gap = float(np.linalg.norm(circle_start(seg) - at.p))
        if gap > 1e-4:
            raise PlanningError("invalid", f"{where}: the circle starts {gap:.3f} m from where "
                                "the probe is; put an approach segment before it")
        planned = PlannedCircle(
            type="circle", t0=at.t, duration=seg.duration, frame=seg.frame.to_pose(),
            radius=seg.radius, sign=1 if seg.direction == "ccw" else -1, profile=seg.profile,
            blend=seg.blend, angle=2.0 * math.pi * seg.turns, orientation=matrix_to_quaternion(at.r),
        )
        end = planned.sign * planned.angle
        at.p = np.array(seg.frame.position, float) + seg.frame.matrix() @ np.array(
            [seg.radius * math.cos(end), seg.radius * math.sin(end), 0.0])
        at.joints = None
        return planned


class Joints:
    """A joint-space path: the probe pose at its end follows from the joints, and the base
    drifts meanwhile (integrated here, so the next segment starts where the probe really is)."""

    def plan(self, seg: JointsSegment, at: Cursor, where: str, following: object | None):
        robot = at.robot
        if at.joints is None:
            raise PlanningError("invalid", f"{where}: a joint path must come first or after "
                                "other joint paths and holds (the joints are unknown after a "
                                "Cartesian segment)")
        field = where.split(" ")[0]
        wps = [at.joints.tolist()] + seg.waypoints_rad()
        for j, w in enumerate(wps[1:]):
            if len(w) != robot.n:
                raise PlanningError("invalid", f"{field}.waypoints[{j}]: {robot.n} "
                                    f"joint values needed, got {len(w)}")
            w_arr = np.array(w)
            if ((w_arr < robot.lower) | (w_arr > robot.upper)).any():
                raise PlanningError("invalid", f"{field}.waypoints[{j}]: outside the joint limits")
        planned = PlannedJoints(type="joints", t0=at.t, duration=seg.duration * (len(wps) - 1),
                                waypoints=wps, step=seg.duration)
        at.base, at.p, at.r = _follow_joints(at.ff, at.base, planned, at.dt)
        at.joints = np.array(wps[-1])
        return planned


class Hold:
    def plan(self, seg: HoldSegment, at: Cursor, where: str, following: object | None):
        return PlannedHold(type="hold", t0=at.t, duration=seg.duration, pose=pose(at.p, at.r),
                           joints=None if at.joints is None else at.joints.tolist())


KINDS: dict[str, SegmentKind] = {
    "approach": Approach(), "line": Line(), "circle": Circle(), "joints": Joints(), "hold": Hold(),
}


def _follow_joints(ff: FreeFloating, base: pin.SE3, seg: PlannedJoints,
                   dt: float) -> tuple[pin.SE3, np.ndarray, np.ndarray]:
    """Base pose and probe pose at the end of a joint path (the base drifts meanwhile)."""
    from .reference import CompiledPlan

    part = CompiledPlan.of_segments([seg.model_copy(update={"t0": 0.0})])
    steps = max(1, int(round(seg.duration / dt)))
    thetas = np.array([part.at(k * dt).joints for k in range(steps + 1)])
    x = integrate_joint_path(ff, base, thetas, dt)
    ev = ff.evaluate(thetas[-1])
    return x, x.translation + x.rotation @ ev.ee_position, x.rotation @ ev.ee_rotation


__all__ = ["KINDS", "Cursor", "PlanningError", "SegmentKind", "circle_start", "pose"]
