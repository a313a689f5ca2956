"""One mission as the viewer knows it: its spec, plan, events and outcome, a bounded history
of its states and clearances (services.viewer.history: fixed memory however long the mission)
as rows of numbers, and the problems with its stream. A bad payload, an unknown robot or a
state that does not fit its robot becomes a `Problem` of its mission, shown in the GUI, never
an exception. services.viewer.model holds the many missions of a viewer.
"""

from __future__ import annotations

import time
from collections import OrderedDict, deque
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from services.geometry import quaternion_angle, quaternion_to_matrix, rotate
from services.messages import (
    Clearance,
    CollisionSummary,
    MissionEvent,
    MissionSpec,
    MissionSummary,
    Plan,
    RobotState,
)

from .coverage import CoverageTimeline, Region
from .history import History

# State row columns (History): time, base pose, probe, system CoM, carrier CoM, errors, joints;
# a robot with reaction wheels has its WheelColumns after the joints.
T, BASE, BASE_Q, EE, COM, BASE_COM, ERR_POS, ERR_ROT, SIGMA, SEQ, Q = (
    0, slice(1, 4), slice(4, 8), slice(8, 11), slice(11, 14), slice(14, 17), 17, 18, 19, 20, 21)
# Target row columns (a target that moves: its pose in each state): time, position, quaternion.
TG_T, TG_POSITION, TG_Q = 0, slice(1, 4), slice(4, 8)
TARGET_COLUMNS = 8
# Clearance row columns.
C_T, C_DIST, C_HIT, C_BELOW, C_PA, C_PB, C_PAIR = 0, 1, 2, 3, slice(4, 7), slice(7, 10), 10
CLEARANCE_COLUMNS = 11
MAX_PAIR_NAMES = 1024  # distinct collision pairs remembered per mission
MAX_SEGMENT_NAMES = 256  # distinct segment labels remembered per mission
MAX_PROBLEMS = 16  # kinds of problem remembered per mission (and per viewer)
STREAMING = ("accepted", "queued", "planned", "running")
# How far a mission has come. Events from different services arrive in any order (the
# kinematics' `running` often before the planner's `planned`): the status never goes back.
STAGE = {"streaming": -1, "accepted": 0, "planned": 1, "queued": 2, "running": 3}
GREEN, AMBER, RED = (40, 200, 80), (255, 176, 0), (230, 40, 40)


@dataclass(frozen=True)
class WheelColumns:
    """Where a wheeled robot's state row keeps its reaction wheels: their angles (rad), speeds
    (rad/s) and torques (N m), the carrier's attitude error (rad; nan while the attitude control
    is off) and the segment flown (its number in MissionView.segments)."""

    angles: slice
    rates: slice
    torques: slice
    attitude_error: int
    segment: int

    @staticmethod
    def of(joints: int, wheels: int) -> WheelColumns:
        w = Q + joints
        return WheelColumns(slice(w, w + wheels), slice(w + wheels, w + 2 * wheels),
                            slice(w + 2 * wheels, w + 3 * wheels), w + 3 * wheels, w + 3 * wheels + 1)


@dataclass(frozen=True)
class RobotInfo:
    """What the viewer needs of a robot model to accept its states."""

    name: str
    joints: int
    base_lever: tuple[float, float, float]  # carrier CoM in the base frame
    wheels: int = 0  # reaction wheels (none: the rows are those of a robot without)
    wheel_rate_limit: tuple[float, ...] = ()  # rad/s, each wheel's top speed
    wheel_names: tuple[str, ...] = ()

    @property
    def columns(self) -> int:
        """The width of its state rows."""
        return Q + self.joints + (3 * self.wheels + 2 if self.wheels else 0)

    @property
    def wheel_columns(self) -> WheelColumns | None:
        return WheelColumns.of(self.joints, self.wheels) if self.wheels else None


def default_robot_info(name: str, ee_frame: str, digest: str = "") -> RobotInfo:
    from services.robot import load_robot

    robot = load_robot(name, ee_frame, digest)
    return RobotInfo(robot.name, robot.n, tuple(float(v) for v in robot.model.inertias[1].lever),
                     robot.nw, tuple(float(v) for v in robot.wheel_rate_limit),
                     tuple(robot.wheel_names))


@dataclass(frozen=True)
class Phase:
    """The segment a state was flown in: its label, its number in the plan (1 …, None when the
    plan is not known or has no segment of that label then), of how many, and its attitude
    control (off, hold, slew; "" if not known)."""

    label: str
    number: int | None
    of: int
    attitude: str


@dataclass
class Problem:
    """One kind of trouble with a mission's stream: how often, and the latest words."""

    what: str
    text: str
    count: int = 1
    wall: float = field(default_factory=time.time)


def note_problem(problems: OrderedDict[str, Problem], what: str, text: str) -> None:
    """Count one more `what` in `problems`, with its latest words; the 16 newest kinds kept."""
    p = problems.get(what)
    if p is None:
        problems[what] = Problem(what, text)
        while len(problems) > MAX_PROBLEMS:
            problems.popitem(last=False)
    else:
        p.count, p.text, p.wall = p.count + 1, text, time.time()


def format_mm(distance: float) -> str:
    """A distance (m) as the viewer writes it everywhere: in mm, as the plots and `flyalong
    simulate` do."""
    return f"{distance * 1e3:.1f} mm"


class PaceMeter:
    """How fast a stream's mission time advances against the wall clock: 4 for a mission
    flown at real-time factor 4, or replayed 4 times as fast as it was flown. Measured over the
    last `window` wall seconds (a few hundred samples kept at most); None until it has seen
    `at_least` of a second of them."""

    def __init__(self, window: float = 2.0, at_least: float = 0.5, keep: int = 256) -> None:
        self.window, self.at_least = window, at_least
        self.samples: deque[tuple[float, float]] = deque(maxlen=keep)  # (wall, mission t)

    def add(self, wall: float, t: float) -> None:
        if self.samples and wall - self.samples[-1][0] < self.window / 128:
            return  # at most ~128 samples per window, whatever the state rate
        self.samples.append((wall, t))
        while len(self.samples) > 2 and wall - self.samples[1][0] >= self.window:
            self.samples.popleft()

    def pace(self) -> float | None:
        if len(self.samples) < 2:
            return None
        (w0, t0), (w1, t1) = self.samples[0], self.samples[-1]
        if w1 - w0 < self.at_least:
            return None
        return (t1 - t0) / (w1 - w0)

    def last_wall(self) -> float | None:
        return self.samples[-1][0] if self.samples else None


def clearance_colour(distance: float, margin: float, in_collision: bool,
                     below_margin: bool) -> tuple[int, int, int]:
    """Red: touching or inside the mission's safety clearance; amber: within twice it."""
    if in_collision or below_margin or distance < margin:
        return RED
    if distance < 2.0 * margin:
        return AMBER
    return GREEN


class MissionView:
    """Everything received about one mission (live, or read from a recording)."""

    def __init__(self, view_id: str, mission_id: str, source: str, capacity: int) -> None:
        self.view_id = view_id
        self.mission_id = mission_id
        self.source = source  # "live" or the recording's file name
        self.capacity = capacity
        self.spec: MissionSpec | None = None
        self.plan: Plan | None = None
        self.summary: MissionSummary | None = None
        self.verdict: CollisionSummary | None = None
        self.outcome: MissionEvent | None = None  # the terminal event
        self.verdict_text = ""  # the outcome's collision verdict, once it is known
        self.status = "streaming" if source == "live" else "recorded"
        self.replay = False  # its spec or plan came on the replay keys (`flyalong replay`)
        self.pace = PaceMeter()  # mission seconds per wall second, as the states arrive
        self.status_detail = ""
        self.robot: RobotInfo | None = None
        self.robot_error: str | None = None
        self.states: History | None = None
        self.clearances = History(CLEARANCE_COLUMNS, capacity)
        self.targets: History | None = None  # where a moving target is (its states' target_pose)
        self.coverage = CoverageTimeline()  # its looks per region sample (…/coverage)
        self.region: Region | None = None  # the plan's region, drawn coloured by those looks
        self.region_tried = False
        self.pairs: list[tuple[str, str]] = []
        self._pair_numbers: dict[tuple[str, str], int] = {}  # index of each in `pairs`
        self.segments: list[str] = []  # the segment labels of its states (a wheeled robot's)
        self._segment_numbers: dict[str, int] = {}
        self.problems: OrderedDict[str, Problem] = OrderedDict()
        self.states_received = 0
        self.states_rejected = 0
        self.last_activity = time.monotonic()

    # ---- what it is

    @property
    def streaming(self) -> bool:
        """Still receiving: a live mission that has not ended."""
        return self.source == "live" and self.status in (*STREAMING, "streaming")

    @property
    def margin(self) -> float:
        return self.spec.safety_clearance if self.spec is not None else 0.05

    def span(self) -> tuple[float, float] | None:
        if self.states is None or self.states.last is None:
            return None
        return float(self.states.rows[0, T]), float(self.states.last[T])

    def problem(self, what: str, text: str) -> None:
        note_problem(self.problems, what, text)

    # ---- what arrives

    def on_spec(self, spec: MissionSpec, robots: Callable[[str, str], RobotInfo]) -> None:
        self.spec = spec
        self.problems.pop("spec", None)  # it came after all (after the first states)
        self._use_robot(spec.robot, spec.ee_frame, robots)

    def on_plan(self, plan: Plan, robots: Callable[..., RobotInfo]) -> None:
        """The plan: its robot by name and digest where the spec's name found none here (an
        upload on another host: this host's catalogue fetches it)."""
        self.plan = plan
        if self.robot is None and self.robot_error is not None and plan.robot_digest:
            self._use_robot(plan.robot, plan.ee_frame,
                            lambda name, ee: robots(name, ee, plan.robot_digest))
            if self.robot is not None:
                self.problems.pop("robot", None)

    def _use_robot(self, name: str, ee_frame: str, robots: Callable[[str, str], RobotInfo]) -> None:
        try:
            info = robots(name, ee_frame)
        except Exception as err:  # RobotModelError, or a model file that cannot be read
            self.robot, self.robot_error = None, f"robot {name!r}: {err}"
            self.problem("robot", self.robot_error)
            return
        if self.robot is not None and self.robot.columns != info.columns:
            self.states = None  # a different robot: the history no longer fits
        self.robot, self.robot_error = info, None

    def on_state(self, state: RobotState, robots: Callable[[str, str], RobotInfo],
                 wall: float | None = None) -> None:
        self.states_received += 1
        if self.robot is None and self.robot_error is None:
            # No spec seen (the viewer started after it was published): the spec's default.
            default = MissionSpec.model_fields
            self._use_robot(default["robot"].default, default["ee_frame"].default, robots)
            if self.robot is not None:
                self.problem("spec", "no spec received (viewer started late?): assuming robot "
                             f"{self.robot.name!r} and no target")
        if self.robot is None:
            self.states_rejected += 1
            self.problem("state", f"{self.states_rejected} states not drawn: {self.robot_error}")
            return
        n = self.robot.joints
        if len(state.q) != n:
            self.states_rejected += 1
            self.problem("state", f"state seq {state.seq}: q has {len(state.q)} values, robot "
                         f"{self.robot.name!r} has {n} joints ({self.states_rejected} rejected)")
            return
        wheels = self.robot.wheel_columns
        k = self.robot.wheels
        if wheels is not None and any(len(x) not in (0, k) for x in
                                      (state.wheels, state.wheel_rates, state.wheel_torques)):
            self.states_rejected += 1
            self.problem("state", f"state seq {state.seq}: {len(state.wheels)} wheel angles, "
                         f"{len(state.wheel_rates)} speeds and {len(state.wheel_torques)} torques; "
                         f"robot {self.robot.name!r} has {k} reaction wheels "
                         f"({self.states_rejected} rejected)")
            return
        row = np.empty(self.robot.columns)
        row[T] = state.t
        row[BASE] = state.base.position
        row[BASE_Q] = state.base.quaternion
        row[EE] = state.ee.position
        row[COM] = state.com
        row[BASE_COM] = row[BASE] + rotate(row[BASE_Q], np.asarray(self.robot.base_lever))
        row[ERR_POS], row[ERR_ROT], row[SIGMA], row[SEQ] = state.err_pos, state.err_rot, \
            state.sigma_min, state.seq
        row[Q:Q + n] = state.q
        finite = row
        if wheels is not None:
            row[wheels.angles] = state.wheels or 0.0
            row[wheels.rates] = state.wheel_rates or 0.0
            row[wheels.torques] = state.wheel_torques or 0.0
            row[wheels.segment] = self._segment_index(state.segment)
            off = state.attitude_error is None  # the attitude control is off: nan, as None
            row[wheels.attitude_error] = 0.0 if off else state.attitude_error
            finite = row.copy()
            if off:
                row[wheels.attitude_error] = np.nan
        if not np.isfinite(finite).all():
            self.states_rejected += 1
            self.problem("state", f"state seq {state.seq}: non-finite values "
                         f"({self.states_rejected} rejected)")
            return
        if self.states is None:
            self.states = History(len(row), self.capacity)
        elif self.states.last is not None and state.t < self.states.last[T]:
            self.states_rejected += 1
            self.problem("state", f"state seq {state.seq}: time {state.t:g} s goes back from "
                         f"{self.states.last[T]:g} s ({self.states_rejected} rejected)")
            return
        self.states.append(row)
        if state.target_pose is not None:
            if self.targets is None:
                self.targets = History(TARGET_COLUMNS, self.capacity)
            self.targets.append(np.array([state.t, *state.target_pose.position,
                                          *state.target_pose.quaternion]))
        if wall is not None:
            self.pace.add(wall, state.t)
        if self.source == "live" and self.status == "streaming":
            self.status = "running"

    def on_state_rows(self, rows: np.ndarray, wall: float | None = None) -> bool:
        """A block of states at once (services.viewer.rows: on_state's rows, read without a
        pydantic model each), taken only if on_state would take every one of them: the robot
        known and of the rows' joints, every value finite, the time never going back. Else
        False and nothing changed: the caller gives the block to on_state line by line, which
        says what is wrong. (Its states arrived together: the pace meter takes the first.)"""
        if self.robot is None or self.robot.wheels or rows.shape[1] != self.robot.columns \
                or not np.isfinite(rows).all():
            return False
        if self.states is not None and self.states.columns != rows.shape[1]:
            return False
        t = rows[:, T]
        last = self.states.last if self.states is not None else None
        if (last is not None and t[0] < last[T]) or bool((t[1:] < t[:-1]).any()):
            return False
        self.states_received += len(rows)
        if self.states is None:
            self.states = History(rows.shape[1], self.capacity)
        self.states.extend(rows)
        if wall is not None:
            self.pace.add(wall, float(t[0]))
        if self.source == "live" and self.status == "streaming":
            self.status = "running"
        return True

    def on_clearance_rows(self, rows: np.ndarray, pairs: list[tuple[str, str]]) -> bool:
        """A block of clearances at once (services.viewer.rows), their closest pairs named in
        `pairs`: taken only if on_clearance would take every one (the time never going back);
        else False and nothing changed."""
        t = rows[:, C_T]
        last = self.clearances.last
        if (last is not None and t[0] < last[C_T]) or bool((t[1:] < t[:-1]).any()):
            return False
        rows[:, C_PAIR] = [self._pair_index(p) for p in pairs]
        self.clearances.extend(rows)
        return True

    def _pair_index(self, pair: tuple[str, str]) -> int:
        """The pair's number in `pairs` (a new one numbered; -1 once MAX_PAIR_NAMES are)."""
        index = self._pair_numbers.get(pair)
        if index is None:
            if len(self.pairs) >= MAX_PAIR_NAMES:
                return -1
            self.pairs.append(pair)
            index = self._pair_numbers[pair] = len(self.pairs) - 1
        return index

    def _segment_index(self, label: str) -> int:
        """The label's number in `segments` (a new one numbered; -1 once MAX_SEGMENT_NAMES are)."""
        index = self._segment_numbers.get(label)
        if index is None:
            if len(self.segments) >= MAX_SEGMENT_NAMES:
                return -1
            self.segments.append(label)
            index = self._segment_numbers[label] = len(self.segments) - 1
        return index

    def segment_name(self, row: np.ndarray) -> str:
        """The segment a (wheeled robot's) state row was flown in ("" if not known)."""
        wheels = self.robot.wheel_columns if self.robot is not None else None
        if wheels is None or len(row) <= wheels.segment:
            return ""
        i = int(row[wheels.segment])
        return self.segments[i] if 0 <= i < len(self.segments) else "?"

    def on_clearance(self, c: Clearance) -> None:
        index = self._pair_index((c.closest.a, c.closest.b))
        row = np.empty(CLEARANCE_COLUMNS)
        row[C_T], row[C_DIST], row[C_HIT], row[C_BELOW] = c.t, c.min_distance, c.in_collision, \
            c.below_margin
        row[C_PA], row[C_PB], row[C_PAIR] = c.closest.point_a, c.closest.point_b, index
        last = self.clearances.last
        if not np.isfinite(row).all() or (last is not None and c.t < last[C_T]):
            self.problem("clearance", f"clearance seq {c.seq}: not usable (non-finite or out of order)")
            return
        self.clearances.append(row)

    def on_event(self, e: MissionEvent) -> None:
        """The status follows the events; the first terminal one is the outcome (status and
        verdict), and nothing after it changes that."""
        if self.outcome is not None:
            return
        if e.kind == "warning":
            self.problem("warning", f"{e.reason}: {e.detail}")
            return
        if e.kind in ("claimed", "released"):
            return  # an instance of a service took it or gave it up: no stage of the mission
        if STAGE.get(e.kind, 9) < STAGE.get(self.status, -1):
            return  # a stage the mission is already past
        if self.source == "live" or e.terminal:
            self.status = e.kind
        self.status_detail = (f"{e.reason}: " if e.reason else "") + e.detail
        if e.terminal:
            self.outcome = e
            self.verdict_text = e.verdict or "unchecked"
        if e.kind == "failed":
            self.problem("failed", f"mission failed ({e.reason}): {e.detail}")

    # ---- what is shown

    def sample(self, t: float) -> np.ndarray | None:
        return self.states.at(t) if self.states is not None else None

    def target_at(self, t: float) -> tuple[np.ndarray, np.ndarray] | None:
        """Where a moving target is at t (position, rotation matrix): its pose in the state
        shown at t; None for a target that does not move (it is where the spec puts it)."""
        row = self.targets.at(t) if self.targets is not None else None
        if row is None:
            return None
        return row[TG_POSITION].copy(), quaternion_to_matrix(row[TG_Q])

    def clearance_at(self, t: float) -> np.ndarray | None:
        row = self.clearances.at(t)
        if row is None or row[C_T] > t:
            return None
        return row

    def phase(self, row: np.ndarray) -> Phase | None:
        """The segment a wheeled robot's state row was flown in, with its place in the plan and
        its attitude control (the plan's segment of that label under way at the row's time);
        None for a robot without wheels."""
        label = self.segment_name(row)
        if not label:
            return None
        segments = self.plan.segments if self.plan is not None else []
        t = float(row[T])
        under_way = [i for i, seg in enumerate(segments) if seg.t0 <= t + 1e-9 and seg.label == label]
        if not under_way:
            return Phase(label, None, len(segments), "")
        i = under_way[-1]
        return Phase(label, i + 1, len(segments), segments[i].attitude)

    def attitude_from_goal(self, rows: np.ndarray) -> np.ndarray | None:
        """How far (rad) the carrier of each (wheeled robot's) state row is from where its
        attitude control takes it, as the summary's phases measure it: while the control is
        off, from its attitude at the mission's start; holding, from the attitude held (the
        state's attitude error: its reference is its goal); slewing (a slew, a restabilize),
        from the plan's goal of the slew (the state's error is to the slew's moving reference,
        ~0 throughout). None for a robot without wheels."""
        robot = self.robot
        wheels = robot.wheel_columns if robot is not None else None
        if robot is None or wheels is None or rows.ndim != 2 or rows.shape[1] != robot.columns:
            return None
        if self.plan is not None:
            start = np.asarray(self.plan.start.base.quaternion, float)
        elif self.states is not None and self.states.count:
            start = self.states.rows[0, BASE_Q]
        else:
            start = rows[0, BASE_Q]
        out = np.atleast_1d(np.asarray(quaternion_angle(start, rows[:, BASE_Q]), float)).copy()
        error = rows[:, wheels.attitude_error]
        on = ~np.isnan(error)
        out[on] = error[on]
        segments = self.plan.segments if self.plan is not None else []
        t = rows[:, T]
        for i, seg in enumerate(segments):
            goal = getattr(seg, "slew_to", None) if seg.attitude == "slew" else None
            goal = getattr(seg, "to", None) if seg.type == "restabilize" else goal
            if goal is None or len(goal) != 4:
                continue
            end = segments[i + 1].t0 if i + 1 < len(segments) else np.inf
            mask = on & (t >= seg.t0 - 1e-9) & (t < end - 1e-9)
            if mask.any():
                out[mask] = quaternion_angle(np.asarray(goal, float), rows[mask][:, BASE_Q])
        return out

    def pair_name(self, row: np.ndarray) -> tuple[str, str]:
        i = int(row[C_PAIR])
        return self.pairs[i] if 0 <= i < len(self.pairs) else ("?", "?")
