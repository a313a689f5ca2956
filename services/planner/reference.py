"""Evaluate a Plan at any time: the desired probe pose and twist (or joints, in joint segments).

A Plan message is compiled once into numpy form, because the controller asks for the
reference at every control step.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import pinocchio as pin

from services.geometry import quaternion_to_matrix
from services.messages import (
    Plan,
    PlannedCircle,
    PlannedHold,
    PlannedJoints,
    PlannedLine,
    PlannedSegment,
    Pose,
)

from .profiles import angle_profile, quintic_in_time


def pose_matrix(pose: Pose) -> tuple[np.ndarray, np.ndarray]:
    return np.array(pose.position, float), quaternion_to_matrix(pose.quaternion)


Target = tuple[np.ndarray | None, np.ndarray | None, np.ndarray | None]
Rates = tuple[np.ndarray, np.ndarray, np.ndarray | None]


@dataclass
class Reference:
    """Desired probe pose (world) and twist (world-aligned, at the probe), or, in joint-space
    segments, desired joints and rates (the pose is then None: it follows from the joints)."""

    position: np.ndarray | None
    rotation: np.ndarray | None
    velocity: np.ndarray
    angular_velocity: np.ndarray
    joints: np.ndarray | None = None  # set in joint-space segments
    joint_rates: np.ndarray | None = None
    segment: int = 0
    label: str = ""


class Part(Protocol):
    """One planned segment as functions of its local time t ∈ [0, duration]."""

    def target(self, t: float) -> Target: ...
    def rates(self, t: float) -> Rates: ...
    def arrays(self) -> dict: ...  # what the compiled loop evaluates target() from (native/)


class _Line:
    def __init__(self, seg: PlannedLine) -> None:
        self.p0, self.r0 = pose_matrix(seg.start)
        p1, r1 = pose_matrix(seg.end)
        self.dp = p1 - self.p0
        self.w = pin.log3(self.r0.T @ r1)  # rotation in the start frame
        self.w_world = self.r0 @ self.w
        self.turns = bool(np.any(self.w))
        self.duration = seg.duration

    def target(self, t: float) -> Target:
        s = quintic_in_time(t, self.duration)[0]
        rot = self.r0 @ pin.exp3(s * self.w) if self.turns else self.r0
        return self.p0 + s * self.dp, rot, None

    def rates(self, t: float) -> Rates:
        ds = quintic_in_time(t, self.duration)[1]
        return ds * self.dp, ds * self.w_world, None

    def arrays(self) -> dict:
        return {"kind": "line", "p0": self.p0, "r0": self.r0, "dp": self.dp, "w": self.w,
                "turns": self.turns}


class _Circle:
    def __init__(self, seg: PlannedCircle) -> None:
        self.c, rc = pose_matrix(seg.frame)
        self.e1, self.e2 = seg.radius * rc[:, 0], seg.radius * rc[:, 1]
        self._lists = (self.c.tolist(), self.e1.tolist(), self.e2.tolist())
        _, self.rot = pose_matrix(Pose(position=[0, 0, 0], quaternion=seg.orientation))
        self.seg = seg

    def angle(self, t: float) -> tuple[float, float]:
        s = self.seg
        th, dth, _ = angle_profile(s.profile, t, s.duration, s.angle, s.blend)
        return s.sign * th, s.sign * dth

    def target(self, t: float) -> Target:
        th = self.angle(t)[0]
        # c + cos θ e1 + sin θ e2 on Python floats, in numpy's order (the same numbers): this
        # runs every control step, where one small-array call costs more than the sum.
        co, si = math.cos(th), math.sin(th)
        (c1, c2, c3), (a1, a2, a3), (b1, b2, b3) = self._lists
        return np.array((c1 + co * a1 + si * b1, c2 + co * a2 + si * b2,
                         c3 + co * a3 + si * b3)), self.rot, None

    def rates(self, t: float) -> Rates:
        th, dth = self.angle(t)
        return dth * (math.cos(th) * self.e2 - math.sin(th) * self.e1), np.zeros(3), None

    def arrays(self) -> dict:
        s = self.seg
        return {"kind": "circle", "c": self.c, "e1": self.e1, "e2": self.e2, "rot": self.rot,
                "profile": s.profile, "angle": float(s.angle), "blend": float(s.blend),
                "sign": float(s.sign)}


class _Hold:
    def __init__(self, seg: PlannedHold) -> None:
        self.p, self.r = pose_matrix(seg.pose)
        self.q = None if seg.joints is None else np.array(seg.joints, float)

    def target(self, t: float) -> Target:
        if self.q is None:
            return self.p, self.r, None
        return None, None, self.q

    def rates(self, t: float) -> Rates:
        return np.zeros(3), np.zeros(3), None if self.q is None else np.zeros_like(self.q)

    def arrays(self) -> dict:
        return {"kind": "hold", "p": self.p, "r": self.r, "q": self.q}


class _Joints:
    def __init__(self, seg: PlannedJoints) -> None:
        self.w = np.array(seg.waypoints, float)
        self.step = seg.step

    def _piece(self, t: float) -> tuple[int, float, float]:
        k = min(int(t // self.step), len(self.w) - 2)
        s, ds, _ = quintic_in_time(t - k * self.step, self.step)
        return k, s, ds

    def target(self, t: float) -> Target:
        k, s, _ = self._piece(t)
        return None, None, self.w[k] + s * (self.w[k + 1] - self.w[k])

    def rates(self, t: float) -> Rates:
        k, _, ds = self._piece(t)
        return np.zeros(3), np.zeros(3), ds * (self.w[k + 1] - self.w[k])

    def arrays(self) -> dict:
        return {"kind": "joints", "waypoints": self.w, "step": float(self.step)}


# The part class of each planned segment type.
PARTS: dict[str, type] = {"line": _Line, "circle": _Circle, "hold": _Hold, "joints": _Joints}


class CompiledPlan:
    """The plan as functions of time. Before the start it is the start, after the end the end.

    `target(t)` → (position, rotation, joints), the fast path the controller uses: a
    Cartesian segment gives (p, R, None), a joint-space one (None, None, θ). `at(t)` adds the
    rates, for display and checks.
    """

    def __init__(self, plan: Plan) -> None:
        self._compile(plan.segments, plan.duration)

    @classmethod
    def of_segments(cls, segments: list[PlannedSegment]) -> CompiledPlan:
        """Planned segments on their own (the planner evaluates a joint path while planning)."""
        out = cls.__new__(cls)
        out._compile(segments, sum(s.duration for s in segments))
        return out

    def _compile(self, segments: list[PlannedSegment], duration: float) -> None:
        self.segments = segments
        self.starts = [s.t0 for s in segments]
        self.parts: list[Part] = [PARTS[seg.type](seg) for seg in segments]
        self.duration = duration
        self._last = 0

    def arrays(self) -> list[dict]:
        """Every part as the compiled mission loop takes it (services.native): the same floats
        target() computes from, with each segment's start and duration."""
        return [{**part.arrays(), "t0": float(seg.t0), "duration": float(seg.duration)}
                for seg, part in zip(self.segments, self.parts, strict=True)]

    def segment_index(self, t: float) -> int:
        return max(0, bisect.bisect_right(self.starts, t) - 1)

    def _local(self, t: float) -> tuple[int, float]:
        i = self._last
        seg = self.segments[i]
        # Callers walk forward in time: the segment of the last call is almost always right.
        if not seg.t0 <= t < seg.t0 + seg.duration:
            i = self._last = self.segment_index(t)
            seg = self.segments[i]
        return i, min(max(t - seg.t0, 0.0), seg.duration)

    def target(self, t: float) -> Target:
        i, tl = self._local(t)
        return self.parts[i].target(tl)

    def at(self, t: float) -> Reference:
        i, tl = self._local(t)
        p, r, q = self.parts[i].target(tl)
        v, w, dq = self.parts[i].rates(tl)
        return Reference(p, r, v, w, q, dq, i, self.segments[i].label)
