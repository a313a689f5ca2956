"""One mission as the collision service sees it on the bus, without the bus: its spec, its
states (held until the spec is there: the two travel different paths), the end of its stream,
and what to publish. service.py only moves bytes in and out of these.

The stream has ended when the kinematics' summary (which counts the states it sent) or a
terminal event of another service has arrived, and then either every counted state has
been checked or no state has come for GRACE seconds.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

from services.messages import Clearance, CollisionSummary, MissionSpec, RobotState
from services.robot import Robot, RobotModelError, load_robot

from . import MissionCollisionError, checker_for
from .checker import ClearanceChecker

GRACE = 2.0  # s without a state after the end marker, when the state count is unknown
SPEC_WAIT = 10.0  # s states may wait for their spec before they are dropped
MAX_PENDING = 20_000  # states held while the spec is missing
IDLE = 300.0  # s without any message: the end marker was lost; finish with what was checked


@dataclass
class Checked:
    """What one state gives: its Clearance, and the first-contact report if contact began."""

    clearance: Clearance
    contact_detail: str | None = None
    contact_time: float | None = None


class MissionWatch:
    def __init__(self, mission_id: str, now: float,
                 robot_loader: Callable[[str, str], Robot] = load_robot) -> None:
        self.mission_id = mission_id
        self.created = now
        self.last_activity = now
        self.spec: MissionSpec | None = None
        self.checker: ClearanceChecker | None = None
        self.error: str | None = None  # the collision world could not be built
        self.pending: deque[RobotState] = deque(maxlen=MAX_PENDING)
        self.ended_at: float | None = None
        self.expected: int | None = None
        self.contact_reported = False
        self._load = robot_loader

    @property
    def checked(self) -> int:
        return self.checker.tracker.states if self.checker is not None else 0

    def on_spec(self, spec: MissionSpec, now: float) -> tuple[str | None, list[Checked]]:
        """Build the checker. Returns (a failure detail to publish as `failed`/`invalid`, or
        None; the results of states that were waiting for it)."""
        self.spec = spec
        self.last_activity = now
        report = None
        try:
            self.checker = checker_for(spec, self._load(spec.robot, spec.ee_frame))
        except MissionCollisionError as err:
            self.error = report = str(err)  # only this service knows the target is bad
        except RobotModelError as err:
            self.error = f"robot: {err}"  # the planner reports a bad robot already
        waiting, self.pending = list(self.pending), deque(maxlen=MAX_PENDING)
        return report, [c for s in waiting if (c := self.on_state(s, now)) is not None]

    def on_state(self, state: RobotState, now: float) -> Checked | None:
        self.last_activity = now
        if self.spec is None:
            self.pending.append(state)
            return None
        if self.checker is None:
            return None  # nothing can be checked (reported at the spec, if it was ours to)
        clearance = self.checker.check(state)
        tracker = self.checker.tracker
        if tracker.contact is not None and not self.contact_reported:
            self.contact_reported = True
            a, b = tracker.pair(tracker.contact.pair)
            return Checked(clearance, f"{a} touches {b} at t={tracker.contact.time:.3f} s "
                           f"(distance {clearance.min_distance * 1e3:.1f} mm at the state "
                           f"t={state.t:.3f} s)", tracker.contact.time)
        return Checked(clearance)

    def on_end(self, now: float, states: int | None = None) -> None:
        """The stream's end marker: the kinematics' summary (with its state count) or a
        terminal event."""
        if self.ended_at is None:
            self.ended_at = now
        if states is not None:
            self.expected = states

    def done(self, now: float) -> bool:
        if self.ended_at is None:
            # A watch that never got its spec (states of a mission we missed the start of), or
            # whose end never came (the monitor normally ends a mission whose service died).
            return (self.spec is None and now - self.created > SPEC_WAIT) or \
                now - self.last_activity > IDLE
        if self.expected is not None and self.checked >= self.expected:
            return True
        return now - max(self.ended_at, self.last_activity) > GRACE

    def verdict(self) -> CollisionSummary | None:
        return self.checker.summary() if self.checker is not None else None
