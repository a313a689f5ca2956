"""One mission as the collision service sees it on the bus, without the bus: its plan (the
robot and the target by name and digest, the pose, the clearance), its states (held until the
plan is there: the two travel different paths), the questions for its
verdict, and its end. service.py only moves bytes in and out of these.

The verdict goes out when the kinematics asks for it (a query with the number of states it
flew: answered once that many are checked, or after ANSWER_WAIT with what was checked), or,
when nobody asks (the kinematics died), GRACE seconds after another service's terminal event.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable

from services.messages import CollisionSummary, Plan
from services.robot import Robot, RobotModelError, load_robot

from . import MissionCollisionError, checker_for, nothing_to_check
from .checker import ClearanceChecker, ClearanceLine, Configuration

GRACE = 2.0  # s without a state after another service ended the mission
PLAN_WAIT = 10.0  # s states may wait for their plan before they are dropped
MAX_PENDING = 20_000  # states held while the plan is missing
IDLE = 300.0  # s without any message: the end was lost; finish with what was checked
ANSWER_WAIT = 2.5  # s a verdict query may wait for states still on their way
PROGRESS_EVERY = 1.0  # s between two words of progress of a mission (CheckProgress)


def plan_robot(plan: Plan) -> Robot:
    """The plan's robot, by name and digest, from this process's catalogue."""
    return load_robot(plan.robot, plan.ee_frame, plan.robot_digest)


def unchecked(safety_clearance: float, detail: str) -> CollisionSummary:
    return CollisionSummary(verdict="unchecked", safety_clearance=safety_clearance, detail=detail)


class MissionWatch:
    def __init__(self, mission_id: str, now: float,
                 robot_loader: Callable[[Plan], Robot] = plan_robot) -> None:
        self.mission_id = mission_id
        self.created = now
        self.last_activity = now
        self.plan: Plan | None = None
        self.checker: ClearanceChecker | None = None
        self.error: str | None = None  # why this mission cannot be checked
        self.pending: deque[Configuration] = deque(maxlen=MAX_PENDING)
        self.ended_at: float | None = None
        self.asked: tuple[int, float] | None = None  # (states flown, deadline) of a verdict query
        self.heard_of = now  # when the kinematics last heard from us of it: Clearances, progress
        self._load = robot_loader

    @property
    def checked(self) -> int:
        return self.checker.tracker.states if self.checker is not None else 0

    def on_plan(self, plan: Plan, now: float) -> tuple[CollisionSummary | None, list[ClearanceLine]]:
        """Build the checker. Returns (an `unchecked` verdict to publish at once when this
        mission cannot be checked, so that nobody waits for Clearances; the Clearances of the
        states that were waiting for the plan)."""
        self.plan = plan
        self.last_activity = now
        early = None
        try:
            robot = self._load(plan)
        except RobotModelError as err:
            self.error = f"robot: {err}"  # the planner fails the mission: nothing to announce
        else:
            try:
                self.checker = checker_for(plan, robot)
                if self.checker is None:
                    self.error = nothing_to_check(robot)
            except MissionCollisionError as err:
                self.error = f"the collision world could not be built: {err}"
            if self.checker is None:
                early = self.verdict()
        waiting, self.pending = list(self.pending), deque(maxlen=MAX_PENDING)
        return early, self.on_states(waiting, now)

    def on_states(self, states: list[Configuration], now: float) -> list[ClearanceLine]:
        """The Clearances of a block of states, up to the first in contact: the flight ends
        there, and the states after it in the block are not the mission's (never published)."""
        out: list[ClearanceLine] = []
        for s in states:
            c = self.on_state(s, now)
            if c is not None:
                out.append(c)
                if c.in_collision:
                    break
        if out:
            self.heard_of = now
        return out

    def progress_due(self, now: float, backlog: int) -> bool:
        """Whether to tell the kinematics that the check is behind but working on this mission
        (CheckProgress; its gate waits as long as it hears from us): only while messages wait
        (`backlog`: when none do, a block sent would be checked at once, and silence means it
        never came), for a mission still flying, once a PROGRESS_EVERY without its Clearances."""
        if backlog <= 0 or self.plan is None or self.ended_at is not None \
                or now - self.heard_of < PROGRESS_EVERY:
            return False
        self.heard_of = now
        return True

    def on_state(self, state: Configuration, now: float) -> ClearanceLine | None:
        self.last_activity = now
        if self.plan is None:
            self.pending.append(state)
            return None
        if self.checker is None:
            return None  # nothing can be checked (said in the verdict)
        return self.checker.check_line(state)

    def on_query(self, states: int, now: float) -> None:
        self.asked = (states, now + ANSWER_WAIT)
        self.last_activity = now

    def answerable(self, now: float) -> bool:
        """A verdict query can be answered: every state flown is checked, or the wait is over."""
        if self.asked is None:
            return False
        states, deadline = self.asked
        return self.checker is None or self.checked >= states or now >= deadline

    def on_end(self, now: float) -> None:
        """Another service's terminal event (nobody may ask for the verdict)."""
        if self.ended_at is None:
            self.ended_at = now

    def done(self, now: float) -> bool:
        """Finished without a question: ended and quiet, or forgotten by everyone."""
        if self.asked is not None:
            return False
        if self.ended_at is None:
            # A watch that never got its plan (states of a mission we missed the start of), or
            # whose end never came (the monitor normally ends a mission whose service died).
            return (self.plan is None and now - self.created > PLAN_WAIT) or \
                now - self.last_activity > IDLE
        return now - max(self.ended_at, self.last_activity) > GRACE

    def verdict(self) -> CollisionSummary:
        margin = self.plan.safety_clearance if self.plan is not None else 0.0
        if self.checker is None:
            return unchecked(margin, self.error or "the collision service did not see the mission's plan")
        return self.checker.summary() or unchecked(margin, "no state was checked")
