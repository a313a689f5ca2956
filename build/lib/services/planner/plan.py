"""From a MissionSpec to a Plan: resolve every segment to concrete, timed numbers."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from services.kinematics.floating import FreeFloating, integrate_joint_path
from services.messages import (
    ApproachSegment,
    CircleSegment,
    HoldSegment,
    JointsSegment,
    LineSegment,
    MissionSpec,
    Plan,
    PlannedCircle,
    PlannedHold,
    PlannedJoints,
    PlannedLine,
    Pose,
    matrix_to_quaternion,
)
from services.robot import Robot

from .reference import CompiledPlan, pose_matrix

QUINTIC_PEAK_RATE = 1.875  # max ds/dτ of the quintic: peak speed = 1.875 · distance / T
PATH_SAMPLES_PER_SECOND = 20.0
MAX_PATH_SAMPLES = 4000


class PlanningError(ValueError):
    """A mission that cannot be planned. `reason` is a MissionEvent failure reason."""

    def __init__(self, reason: str, detail: str) -> None:
        super().__init__(detail)
        self.reason = reason
        self.detail = detail


def _pose(p: np.ndarray, r: np.ndarray) -> Pose:
    return Pose(position=[float(v) for v in p], quaternion=matrix_to_quaternion(r))


def initial_joints(spec: MissionSpec, robot: Robot) -> np.ndarray:
    theta = np.array(spec.initial.joints_rad(), float)
    field = "initial.joints" if spec.initial.joints is not None else "initial.joints_deg"
    if len(theta) != robot.n:
        raise PlanningError("invalid", f"{field}: robot {robot.name!r} has {robot.n} joints "
                            f"({', '.join(robot.joint_names)}), got {len(theta)} values")
    out = (theta < robot.lower) | (theta > robot.upper)
    if out.any():
        j = int(np.argmax(out))
        raise PlanningError("invalid", f"{field}[{j}]: {math.degrees(theta[j]):.2f} deg is outside "
                            f"the limits of {robot.joint_names[j]}")
    return theta


def initial_base(spec: MissionSpec) -> pin.SE3:
    return pin.SE3(spec.initial.base.matrix(), np.array(spec.initial.base.position, float))


class _Reach:
    """Conservative reachability: the probe stays within the arm's stretched length of the
    first joint (the base drifts little, but this is a necessary condition only)."""

    def __init__(self, robot: Robot, base: pin.SE3, theta: np.ndarray) -> None:
        m = robot.model
        d = m.createData()
        pin.framesForwardKinematics(m, d, robot.configuration(base, theta))
        self.shoulder = d.oMi[2].translation.copy()
        frame = m.frames[robot.ee_frame_id]
        lengths = [np.linalg.norm(m.jointPlacements[j].translation) for j in range(3, m.njoints)]
        # The probe frame hangs off its parent joint through fixed frames: its offset.
        offset = d.oMi[frame.parentJoint].actInv(d.oMf[robot.ee_frame_id]).translation
        self.reach = float(sum(lengths) + np.linalg.norm(offset))

    def check(self, where: str, t: float, p: np.ndarray) -> None:
        dist = float(np.linalg.norm(p - self.shoulder))
        if dist > self.reach:
            raise PlanningError("unreachable", f"{where}: the probe would be {dist:.3f} m from the "
                                f"arm's first joint at t={t:.2f} s, beyond its reach of {self.reach:.3f} m")


def build_plan(spec: MissionSpec, robot: Robot) -> Plan:
    theta = initial_joints(spec, robot)
    base = initial_base(spec)
    ff = FreeFloating(robot)
    ev = ff.evaluate(theta)
    p = base.translation + base.rotation @ ev.ee_position
    r = base.rotation @ ev.ee_rotation
    start = _pose(p, r)
    reach = _Reach(robot, base, theta)
    dt = 1.0 / spec.control.rate_hz
    joints: np.ndarray | None = theta  # known while only joint segments have run
    segments: list = []
    t = 0.0
    for i, seg in enumerate(spec.trajectory):
        where = f"trajectory[{i}] ({seg.type})"
        if isinstance(seg, ApproachSegment):
            nxt = spec.trajectory[i + 1] if i + 1 < len(spec.trajectory) else None
            if not isinstance(nxt, CircleSegment):
                raise PlanningError("invalid", f"{where}: an approach must be followed by a circle")
            goal = _circle_start(nxt)
            dist = float(np.linalg.norm(goal - p))
            duration = seg.duration or max(1.0, QUINTIC_PEAK_RATE * dist / seg.max_speed)
            # Snap the duration to the control grid so segment boundaries fall on steps.
            duration = max(1, round(duration * spec.control.rate_hz)) * dt
            planned = PlannedLine(type="line", t0=t, duration=duration, start=_pose(p, r),
                                  end=_pose(goal, r), label="approach")
            p = goal
            joints = None
        elif isinstance(seg, LineSegment):
            p1, r1 = np.array(seg.to.position, float), seg.to.matrix()
            planned = PlannedLine(type="line", t0=t, duration=seg.duration, start=_pose(p, r),
                                  end=_pose(p1, r1))
            p, r, joints = p1, r1, None
        elif isinstance(seg, CircleSegment):
            c0 = _circle_start(seg)
            gap = float(np.linalg.norm(c0 - p))
            if gap > 1e-4:
                raise PlanningError("invalid", f"{where}: the circle starts {gap:.3f} m from where "
                                    "the probe is; put an approach segment before it")
            planned = PlannedCircle(
                type="circle", t0=t, duration=seg.duration, frame=seg.frame.to_pose(),
                radius=seg.radius, sign=1 if seg.direction == "ccw" else -1, profile=seg.profile,
                blend=seg.blend, angle=2.0 * math.pi * seg.turns,
                orientation=matrix_to_quaternion(r),
            )
            end = planned.sign * planned.angle
            p = np.array(seg.frame.position, float) + seg.frame.matrix() @ np.array(
                [seg.radius * math.cos(end), seg.radius * math.sin(end), 0.0])
            joints = None
        elif isinstance(seg, JointsSegment):
            if joints is None:
                raise PlanningError("invalid", f"{where}: a joint path must come first or after "
                                    "other joint paths and holds (the joints are unknown after a "
                                    "Cartesian segment)")
            wps = [joints.tolist()] + seg.waypoints_rad()
            for j, w in enumerate(wps[1:]):
                if len(w) != robot.n:
                    raise PlanningError("invalid", f"trajectory[{i}].waypoints[{j}]: {robot.n} "
                                        f"joint values needed, got {len(w)}")
                w_arr = np.array(w)
                if ((w_arr < robot.lower) | (w_arr > robot.upper)).any():
                    raise PlanningError("invalid", f"trajectory[{i}].waypoints[{j}]: outside the "
                                        "joint limits")
            planned = PlannedJoints(type="joints", t0=t, duration=seg.duration * (len(wps) - 1),
                                    waypoints=wps, step=seg.duration)
            base, p, r = _follow_joints(ff, base, planned, dt)
            joints = np.array(wps[-1])
        else:
            assert isinstance(seg, HoldSegment)
            planned = PlannedHold(type="hold", t0=t, duration=seg.duration, pose=_pose(p, r),
                                  joints=None if joints is None else joints.tolist())
        segments.append(planned)
        t += planned.duration
    plan = Plan(mission_id=spec.id, duration=t, segments=segments, start_pose=start,
                path_times=[], path=[])
    return _with_path(plan, reach, spec)


def _circle_start(seg: CircleSegment) -> np.ndarray:
    return np.array(seg.frame.position, float) + seg.frame.matrix() @ np.array([seg.radius, 0, 0])


def _follow_joints(ff: FreeFloating, base: pin.SE3, seg: PlannedJoints,
                   dt: float) -> tuple[pin.SE3, np.ndarray, np.ndarray]:
    """Base pose and probe pose at the end of a joint path (the base drifts meanwhile)."""
    part = CompiledPlan(Plan(mission_id="plan", duration=seg.duration,
                             segments=[seg.model_copy(update={"t0": 0.0})],
                             start_pose=Pose(position=[0, 0, 0]), path_times=[], path=[]))
    steps = max(1, int(round(seg.duration / dt)))
    thetas = np.array([part.at(k * dt).joints for k in range(steps + 1)])
    x = integrate_joint_path(ff, base, thetas, dt)
    ev = ff.evaluate(thetas[-1])
    return x, x.translation + x.rotation @ ev.ee_position, x.rotation @ ev.ee_rotation


def _with_path(plan: Plan, reach: _Reach, spec: MissionSpec) -> Plan:
    """Add the display sampling of the probe path, checking reachability on the way."""
    ref = CompiledPlan(plan)
    count = int(min(MAX_PATH_SAMPLES, max(2, plan.duration * PATH_SAMPLES_PER_SECOND)))
    times = np.linspace(0.0, plan.duration, count)
    path: list[list[float]] = []
    kept: list[float] = []
    for t in times:
        r = ref.at(float(t))
        if r.position is None:  # joint segments: the path follows from the joints
            continue
        reach.check(f"trajectory[{r.segment}] ({spec.trajectory[r.segment].type})", float(t),
                    r.position)
        kept.append(float(t))
        path.append([float(v) for v in r.position])
    return plan.model_copy(update={"path_times": kept, "path": path})


__all__ = ["PlanningError", "build_plan", "initial_base", "initial_joints", "pose_matrix"]
