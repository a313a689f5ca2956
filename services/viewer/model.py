"""What the viewer knows and what it should draw: the pure core of the viewer (no viser, no
Zenoh). Payloads go in (`ViewerModel.ingest`), a `Frame` and `Overlays` come out.

Per mission it keeps the spec, the plan, the events, a bounded history of states and
clearances (services.viewer.history: fixed memory however long the mission) and the newest
of each; per viewer, the missions (a bounded number: live ones and the most recent others),
which one is shown, and the play head. A bad payload, an unknown robot or a state that does
not fit its robot becomes a `Problem` of its mission, shown in the GUI, never an exception.
"""

from __future__ import annotations

import math
import threading
import time
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from pydantic import BaseModel

from services.messages import (
    TOPIC_MODELS,
    Clearance,
    CollisionSummary,
    DecodeError,
    MissionEvent,
    MissionSpec,
    MissionSummary,
    Plan,
    RobotState,
    decode,
)

from .history import History, thin
from .playback import Playhead

# State row columns (History): time, base pose, probe, system CoM, carrier CoM, errors, joints.
T, BASE, BASE_Q, EE, COM, BASE_COM, ERR_POS, ERR_ROT, SIGMA, SEQ, Q = (
    0, slice(1, 4), slice(4, 8), slice(8, 11), slice(11, 14), slice(14, 17), 17, 18, 19, 20, 21)
# Clearance row columns.
C_T, C_DIST, C_HIT, C_BELOW, C_PA, C_PB, C_PAIR = 0, 1, 2, 3, slice(4, 7), slice(7, 10), 10
CLEARANCE_COLUMNS = 11
MAX_PAIR_NAMES = 1024  # distinct collision pairs remembered per mission
STREAMING = ("accepted", "queued", "planned", "running")
GREEN, AMBER, RED = (40, 200, 80), (255, 176, 0), (230, 40, 40)


@dataclass(frozen=True)
class RobotInfo:
    """What the viewer needs of a robot model to accept its states."""

    name: str
    joints: int
    base_lever: tuple[float, float, float]  # carrier CoM in the base frame


def default_robot_info(name: str, ee_frame: str) -> RobotInfo:
    from services.robot import load_robot

    robot = load_robot(name, ee_frame)
    return RobotInfo(robot.name, robot.n, tuple(float(v) for v in robot.model.inertias[1].lever))


@dataclass
class Problem:
    """One kind of trouble with a mission's stream: how often, and the latest words."""

    what: str
    text: str
    count: int = 1
    wall: float = field(default_factory=time.time)


def rotate(q_xyzw: np.ndarray, v: np.ndarray) -> np.ndarray:
    """v rotated by the unit quaternion q (x, y, z, w)."""
    u, w = q_xyzw[:3], q_xyzw[3]
    return v + 2.0 * np.cross(u, np.cross(u, v) + w * v)


def relative_rpy_deg(q0: np.ndarray, qs: np.ndarray) -> np.ndarray:
    """Roll, pitch, yaw (deg, URDF convention) of R0ᵀ R for each row of qs (x, y, z, w):
    how far the base has turned since the start, about its own start axes."""
    x0, y0, z0, w0 = -q0[0], -q0[1], -q0[2], q0[3]  # conjugate of q0
    x1, y1, z1, w1 = qs[:, 0], qs[:, 1], qs[:, 2], qs[:, 3]
    w = w0 * w1 - x0 * x1 - y0 * y1 - z0 * z1
    x = w0 * x1 + x0 * w1 + y0 * z1 - z0 * y1
    y = w0 * y1 - x0 * z1 + y0 * w1 + z0 * x1
    z = w0 * z1 + x0 * y1 - y0 * x1 + z0 * w1
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.degrees(np.stack([roll, pitch, yaw], axis=1))


def rotation_angle_deg(q0: np.ndarray, q1: np.ndarray) -> float:
    return math.degrees(2.0 * math.acos(min(1.0, abs(float(np.dot(q0, q1))))))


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
        self.status_detail = ""
        self.robot: RobotInfo | None = None
        self.robot_error: str | None = None
        self.states: History | None = None
        self.clearances = History(CLEARANCE_COLUMNS, capacity)
        self.pairs: list[tuple[str, str]] = []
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
        p = self.problems.get(what)
        if p is None:
            self.problems[what] = Problem(what, text)
            while len(self.problems) > 16:
                self.problems.popitem(last=False)
        else:
            p.count += 1
            p.text = text
            p.wall = time.time()

    # ---- what arrives

    def on_spec(self, spec: MissionSpec, robots: Callable[[str, str], RobotInfo]) -> None:
        self.spec = spec
        self._use_robot(spec.robot, spec.ee_frame, robots)

    def _use_robot(self, name: str, ee_frame: str, robots: Callable[[str, str], RobotInfo]) -> None:
        try:
            info = robots(name, ee_frame)
        except Exception as err:  # RobotModelError, or a model file that cannot be read
            self.robot, self.robot_error = None, f"robot {name!r}: {err}"
            self.problem("robot", self.robot_error)
            return
        if self.robot is not None and self.robot.joints != info.joints:
            self.states = None  # a different robot: the history no longer fits
        self.robot, self.robot_error = info, None

    def on_state(self, state: RobotState, robots: Callable[[str, str], RobotInfo]) -> None:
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
        row = np.empty(Q + n)
        row[T] = state.t
        row[BASE] = state.base.position
        row[BASE_Q] = state.base.quaternion
        row[EE] = state.ee.position
        row[COM] = state.com
        row[BASE_COM] = row[BASE] + rotate(row[BASE_Q], np.asarray(self.robot.base_lever))
        row[ERR_POS], row[ERR_ROT], row[SIGMA], row[SEQ] = state.err_pos, state.err_rot, \
            state.sigma_min, state.seq
        row[Q:] = state.q
        if not np.isfinite(row).all():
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
        if self.source == "live" and self.status == "streaming":
            self.status = "running"

    def on_clearance(self, c: Clearance) -> None:
        pair = (c.closest.a, c.closest.b)
        try:
            index = self.pairs.index(pair)
        except ValueError:
            if len(self.pairs) < MAX_PAIR_NAMES:
                self.pairs.append(pair)
                index = len(self.pairs) - 1
            else:
                index = -1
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

    def clearance_at(self, t: float) -> np.ndarray | None:
        row = self.clearances.at(t)
        if row is None or row[C_T] > t:
            return None
        return row

    def pair_name(self, row: np.ndarray) -> tuple[str, str]:
        i = int(row[C_PAIR])
        return self.pairs[i] if 0 <= i < len(self.pairs) else ("?", "?")


@dataclass
class Frame:
    """What to draw now (one render)."""

    view_id: str | None
    t: float
    mode: str
    speed: float
    span: tuple[float, float] | None
    streaming: bool = False
    robot: str | None = None  # robot model to draw (None: nothing to draw)
    ee_frame: str = "probe"
    state: np.ndarray | None = None  # a state row (columns above)
    target_model: str | None = None
    target_position: tuple[float, float, float] | None = None
    target_rotation: np.ndarray | None = None
    # (point a, point b, distance, colour, (body a, body b)): plain tuples, so frames compare
    clearance: tuple[tuple, tuple, float, tuple[int, int, int], tuple[str, str]] | None = None

    @property
    def key(self) -> tuple:
        """Changes exactly when the drawn robot must change."""
        if self.state is None:
            return (self.view_id, self.robot, None)
        return (self.view_id, self.robot, float(self.state[T]), float(self.state[SEQ]))


@dataclass
class Overlays:
    """The lines: planned path, probe trace so far, carrier CoM trail, start attitude."""

    path: np.ndarray  # (k, 3)
    trace: np.ndarray  # (k, 3)
    trail: np.ndarray  # (k, 3)
    base_start: np.ndarray | None  # (7,): position, quaternion x y z w
    com: np.ndarray | None  # system centre of mass (fixed, if the physics is right)


@dataclass
class Plots:
    t: np.ndarray
    joints_deg: np.ndarray  # (k, n)
    drift_deg: np.ndarray  # (k, 4): roll, pitch, yaw change and total angle
    clearance_t: np.ndarray
    clearance: np.ndarray
    margin: float


class ViewerModel:
    """All missions the viewer knows, the one shown and the play head. Thread-safe: the bus
    thread ingests, the render thread reads, GUI callbacks steer, all under `lock`."""

    def __init__(self, capacity: int = 8192, max_missions: int = 8,
                 robots: Callable[[str, str], RobotInfo] = default_robot_info,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.capacity = capacity
        self.max_missions = max_missions
        self.missions: OrderedDict[str, MissionView] = OrderedDict()
        self.problems: OrderedDict[str, Problem] = OrderedDict()  # not tied to a mission
        self.selected: str | None = None
        self.chosen = False  # the user picked `selected` (then new missions do not take over)
        self.playhead = Playhead()
        self.clock = clock
        self.lock = threading.RLock()
        self._robots = robots
        self._robot_cache: dict[tuple[str, str], RobotInfo | Exception] = {}
        self.version = 0  # bumps whenever the mission list or a status changes

    # ---- input

    def robots(self, name: str, ee_frame: str) -> RobotInfo:
        key = (name, ee_frame)
        if key not in self._robot_cache:
            try:
                self._robot_cache[key] = self._robots(name, ee_frame)
            except Exception as err:
                self._robot_cache[key] = err
            while len(self._robot_cache) > 32:
                self._robot_cache.pop(next(iter(self._robot_cache)))
        got = self._robot_cache[key]
        if isinstance(got, Exception):
            raise got
        return got

    def general_problem(self, what: str, text: str) -> None:
        with self.lock:
            p = self.problems.get(what)
            if p is None:
                self.problems[what] = Problem(what, text)
                while len(self.problems) > 16:
                    self.problems.popitem(last=False)
            else:
                p.count, p.text, p.wall = p.count + 1, text, time.time()
            self.version += 1

    def view(self, view_id: str, mission_id: str, source: str = "live") -> MissionView:
        v = self.missions.get(view_id)
        if v is None:
            v = self.missions[view_id] = MissionView(view_id, mission_id, source, self.capacity)
            self._evict()
            self.version += 1
        v.last_activity = self.clock()
        return v

    def _evict(self) -> None:
        while len(self.missions) > self.max_missions:
            candidates = [v for v in self.missions.values() if v.view_id != self.selected]
            idle = [v for v in candidates if not v.streaming] or candidates
            oldest = min(idle, key=lambda v: v.last_activity)
            del self.missions[oldest.view_id]

    def ingest(self, mission_id: str, topic: str, payload: bytes, view_id: str | None = None,
               source: str = "live") -> None:
        """One message as the bus (or a recording) carries it. Never raises."""
        model = TOPIC_MODELS.get(topic)
        if model is None:
            return  # a topic the viewer does not draw
        with self.lock:
            v = self.view(view_id or mission_id, mission_id, source)
            try:
                message = decode(model, payload)
            except DecodeError as err:
                v.problem(topic, f"{topic}: {err}")
                self.version += 1
                return
            got = getattr(message, "mission_id", mission_id)
            if got != mission_id:
                v.problem(topic, f"{topic}: mission_id {got!r} does not match the key's {mission_id!r}")
                self.version += 1
                return
            self.add(v, topic, message)

    def add(self, v: MissionView, topic: str, message: BaseModel) -> None:
        was = (v.status, len(v.problems), v.robot)
        if topic == "state":
            v.on_state(message, self.robots)  # type: ignore[arg-type]
        elif topic == "clearance":
            v.on_clearance(message)  # type: ignore[arg-type]
        elif topic == "spec":
            v.on_spec(message, self.robots)  # type: ignore[arg-type]
        elif topic == "plan":
            v.plan = message  # type: ignore[assignment]
        elif topic == "events":
            v.on_event(message)  # type: ignore[arg-type]
        elif topic == "summary":
            v.summary = message  # type: ignore[assignment]
        elif topic == "verdict":
            v.verdict = message  # type: ignore[assignment]
        if (v.status, len(v.problems), v.robot) != was:
            self.version += 1
        if v.source == "live" and v.streaming and v.view_id != self.selected:
            current = self.missions.get(self.selected) if self.selected else None
            # A new live mission is shown when nothing else is going on: never while the one
            # shown still streams (two at once would flap), nor over one the user picked.
            if current is None or not (current.streaming or self.chosen):
                self._select(v.view_id, chosen=False)

    # ---- steering (GUI)

    def select(self, view_id: str, chosen: bool = True) -> None:
        with self.lock:
            if view_id in self.missions:
                self._select(view_id, chosen)

    def _select(self, view_id: str, chosen: bool) -> None:
        v = self.missions[view_id]
        self.selected, self.chosen = view_id, chosen
        span = v.span()
        self.playhead = Playhead(speed=self.playhead.speed)
        if not v.streaming and span is not None:
            self.playhead.start_replay(self.clock(), span[0])
        self.version += 1

    def control(self, action: str, value: float | None = None) -> None:
        """play, pause, live, seek (value: mission time), speed (value: factor)."""
        with self.lock:
            v = self.missions.get(self.selected) if self.selected else None
            span = v.span() if v is not None else None
            first, last = span if span is not None else (0.0, 0.0)
            now, ph = self.clock(), self.playhead
            if action == "play":
                ph.play(now, first, last)
            elif action == "pause":
                ph.pause(now, first, last)
            elif action == "live":
                if v is not None and v.streaming:
                    ph.go_live()
                else:
                    ph.seek(last, now, first, last)
            elif action == "seek" and value is not None:
                if ph.mode == "live":
                    ph.pause(now, first, last)
                ph.seek(value, now, first, last)
            elif action == "speed" and value is not None:
                ph.set_speed(value, now, first, last)
            else:
                raise ValueError(f"unknown control {action!r}")

    # ---- output

    def frame(self) -> Frame:
        with self.lock:
            v = self.missions.get(self.selected) if self.selected else None
            ph = self.playhead
            if v is None:
                return Frame(None, 0.0, ph.mode, ph.speed, None)
            span = v.span()
            now = self.clock()
            if span is not None:
                ph.update(now, span[0], span[1], v.streaming)
                t = ph.time(now, span[0], span[1])
            else:
                t = 0.0
            f = Frame(v.view_id, t, ph.mode, ph.speed, span, streaming=v.streaming)
            if v.robot is not None and span is not None:
                f.robot = v.spec.robot if v.spec is not None else v.robot.name
                f.ee_frame = v.spec.ee_frame if v.spec is not None else "probe"
                f.state = v.sample(t)
            if v.spec is not None and v.spec.target is not None:
                f.target_model = v.spec.target.model
                f.target_position = tuple(v.spec.target.pose.position)  # type: ignore[assignment]
                f.target_rotation = v.spec.target.pose.matrix()
            c = v.clearance_at(t)
            if c is not None:
                colour = clearance_colour(float(c[C_DIST]), v.margin, bool(c[C_HIT]), bool(c[C_BELOW]))
                f.clearance = (tuple(c[C_PA].tolist()), tuple(c[C_PB].tolist()), float(c[C_DIST]), colour,
                               v.pair_name(c))
            return f

    def overlays(self, t: float, limit: int = 1500) -> Overlays | None:
        with self.lock:
            v = self.missions.get(self.selected) if self.selected else None
            if v is None:
                return None
            path = np.asarray(v.plan.path, float) if v.plan is not None and v.plan.path \
                else np.zeros((0, 3))
            if v.states is None or v.states.count == 0:
                return Overlays(path, np.zeros((0, 3)), np.zeros((0, 3)), None, None)
            rows = v.states.until(t)
            now = v.sample(t)
            if now is not None and (len(rows) == 0 or rows[-1, T] < now[T]):
                rows = np.vstack([rows, now[None, :]])
            rows = thin(rows, limit)
            first = v.states.rows[0]
            return Overlays(path, rows[:, EE].copy(), rows[:, BASE_COM].copy(),
                            np.concatenate([first[BASE_COM], first[BASE_Q]]),
                            now[COM].copy() if now is not None else None)

    def plots(self, limit: int = 600) -> Plots | None:
        with self.lock:
            v = self.missions.get(self.selected) if self.selected else None
            if v is None or v.states is None or v.states.count == 0:
                return None
            rows = v.states.view()
            if v.states.last is not None and rows[-1, T] < v.states.last[T]:
                rows = np.vstack([rows, v.states.last[None, :]])
            rows = thin(rows, limit)
            q0 = v.states.rows[0, BASE_Q]
            rpy = relative_rpy_deg(q0, rows[:, BASE_Q])
            angle = np.degrees(2 * np.arccos(np.clip(np.abs(rows[:, BASE_Q] @ q0), 0, 1)))
            c = thin(v.clearances.view(), limit)
            return Plots(rows[:, T].copy(), np.degrees(rows[:, Q:]), np.column_stack([rpy, angle]),
                         c[:, C_T].copy(), c[:, C_DIST].copy(), v.margin)

    def listing(self) -> list[MissionView]:
        """Missions for the GUI: the streaming ones first, then the most recent."""
        with self.lock:
            return sorted(self.missions.values(), key=lambda v: (not v.streaming, -v.last_activity))

    def memory(self) -> int:
        """Bytes held in histories (for the stats line and the memory test)."""
        with self.lock:
            return sum((v.states.nbytes if v.states is not None else 0) + v.clearances.nbytes
                       for v in self.missions.values())
