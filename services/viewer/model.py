"""What the viewer knows and what it should draw: the pure core of the viewer (no viser, no
Zenoh). Payloads go in (`ViewerModel.ingest`), a `Frame` and `Overlays` come out.

Per mission, a `MissionView` (services.viewer.mission); per viewer, the missions (a bounded
number: live ones and the most recent others), shared by every browser; per browser, a
`Watch`: the mission it shows, its play head and its world (`ViewerModel.watch`). The model's
own `default` watch is what a browser that connects starts from.
"""

from __future__ import annotations

import threading
import time
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from pydantic import BaseModel

from services.geometry import quaternion_angle, relative_rpy
from services.messages import STREAMED, TOPIC_MODELS, DecodeError, decode, messages_of

from . import rows as stream_rows
from .coverage import Region, region_of
from .history import thin
from .mission import (
    BASE_COM,
    BASE_Q,
    C_BELOW,
    C_DIST,
    C_HIT,
    C_PA,
    C_PB,
    C_T,
    COM,
    EE,
    SEQ,
    MissionView,
    Problem,
    Q,
    RobotInfo,
    T,
    clearance_colour,
    default_robot_info,
    note_problem,
)
from .playback import Playhead
from .world import LVLH, WORLDS, World


@dataclass
class Frame:
    """What to draw now (one render)."""

    view_id: str | None
    t: float
    mode: str
    speed: float
    span: tuple[float, float] | None
    streaming: bool = False
    pace: float | None = None  # mission s per wall s as the states arrive (while they do)
    robot: str | None = None  # robot model to draw (None: nothing to draw)
    ee_frame: str = "probe"
    robot_digest: str = ""  # the plan's: the very model flown ("" before the plan came)
    state: np.ndarray | None = None  # a state row (services.viewer.mission's columns)
    target_model: str | None = None
    target_digest: str = ""
    target_position: tuple[float, float, float] | None = None
    target_rotation: np.ndarray | None = None
    # (point a, point b, distance, colour, (body a, body b)): plain tuples, so frames compare
    clearance: tuple[tuple, tuple, float, tuple[int, int, int], tuple[str, str]] | None = None
    world: str = LVLH  # what `state`, the target and the clearance are drawn in (services.viewer.world)
    # A mission with a coverage: (view, updates out at t); the region's colours change with it
    # (ViewerModel.coverage gives them). None: no coverage to draw.
    coverage: tuple[str, int] | None = None

    @property
    def key(self) -> tuple:
        """Changes exactly when the drawn robot must change."""
        if self.state is None:
            return (self.view_id, self.robot, None)
        return (self.view_id, self.robot, float(self.state[T]), float(self.state[SEQ]), self.world)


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
    clearance_mm: np.ndarray  # mm, as the status, the scene and `flyalong simulate` say it
    margin_mm: float
    # A robot with reaction wheels (None without): their names, speeds (rad/s, (k, K)), and
    # how far the carrier is from its attitude goal (deg, (k,): MissionView.attitude_from_goal,
    # as the summary's phases measure it).
    wheel_names: tuple[str, ...] = ()
    wheel_rates: np.ndarray | None = None
    attitude_error_deg: np.ndarray | None = None


@dataclass(eq=False)
class Watch:
    """What one browser shows: the mission (picked by hand or not), its play head, its world."""

    selected: str | None = None
    chosen: bool = False  # picked by hand (then new missions do not take over)
    playhead: Playhead = field(default_factory=Playhead)
    world: str = LVLH  # what the missions are drawn in (WORLDS)


class ViewerModel:
    """All missions the viewer knows, and what each browser shows of them (`Watch`). Thread-safe:
    the bus thread ingests, the render thread reads, GUI callbacks steer, all under `lock`.
    The steering and output methods take a watch; None is the model's own `default`."""

    def __init__(self, capacity: int = 8192, max_missions: int = 8,
                 robots: Callable[..., RobotInfo] = default_robot_info,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.capacity = capacity
        self.max_missions = max_missions
        self.missions: OrderedDict[str, MissionView] = OrderedDict()
        self.problems: OrderedDict[str, Problem] = OrderedDict()  # not tied to a mission
        self.default = Watch()  # the viewer's own: what a browser that connects starts from
        self.watches: list[Watch] = []  # one per browser connected (watch, unwatch)
        self.clock = clock
        self.lock = threading.RLock()
        self._robots = robots
        self._robot_cache: dict[tuple[str, str, str], RobotInfo | Exception] = {}
        self.version = 0  # bumps whenever the mission list or a status changes

    # The default watch's, as the viewer without a browser (and its tests) speak of them.
    @property
    def selected(self) -> str | None:
        return self.default.selected

    @property
    def chosen(self) -> bool:
        return self.default.chosen

    @property
    def playhead(self) -> Playhead:
        return self.default.playhead

    @property
    def world(self) -> str:
        return self.default.world

    # ---- browsers

    def watch(self) -> Watch:
        """A browser's own watch, registered until `unwatch`: on the default's mission, not
        picked by hand, as a mission is when it is selected (live while it streams, else played
        from its start: `flyalong view` plays the recording from its start in each browser
        that opens it, however long after the viewer started), in the default's world."""
        with self.lock:
            d = self.default
            w = Watch(world=d.world, playhead=Playhead(speed=d.playhead.speed))
            if d.selected in self.missions:
                self._select(w, d.selected, chosen=False)
            self.watches.append(w)
            return w

    def unwatch(self, w: Watch) -> None:
        """The browser left: its watch is let go (its mission may be evicted again)."""
        with self.lock:
            if w in self.watches:
                self.watches.remove(w)

    def _all(self) -> list[Watch]:
        return [self.default, *self.watches]

    # ---- input

    def robots(self, name: str, ee_frame: str, digest: str = "") -> RobotInfo:
        """A robot's info, by name (the spec's) or by name and digest (the plan's)."""
        key = (name, ee_frame, digest)
        if key not in self._robot_cache:
            try:
                self._robot_cache[key] = (self._robots(name, ee_frame, digest) if digest
                                          else self._robots(name, ee_frame))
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
            note_problem(self.problems, what, text)
            self.version += 1

    def view(self, view_id: str, mission_id: str, source: str = "live") -> MissionView:
        v = self.missions.get(view_id)
        if v is None:
            v = self.missions[view_id] = MissionView(view_id, mission_id, source, self.capacity)
            self._evict(keep=view_id)
            self.version += 1
        v.last_activity = self.clock()
        return v

    def _evict(self, keep: str) -> None:
        """Down to `max_missions`, the oldest idle first; never one a browser shows, nor `keep`
        (the one just come: with every other shown, it would go at once and never be seen)."""
        shown = {w.selected for w in self._all()} | {keep}
        while len(self.missions) > self.max_missions:
            candidates = [v for v in self.missions.values() if v.view_id not in shown]
            if not candidates:  # every mission is shown in some browser: none goes yet
                return
            idle = [v for v in candidates if not v.streaming] or candidates
            oldest = min(idle, key=lambda v: v.last_activity)
            del self.missions[oldest.view_id]

    def ingest(self, mission_id: str, topic: str, payload: bytes, view_id: str | None = None,
               source: str = "live", replay: bool = False) -> None:
        """One message as the bus (or a recording) carries it; `replay`: it came on the replay
        keys (a spec or plan that `flyalong replay` kept away from the services). Never raises."""
        model = TOPIC_MODELS.get(topic)
        if model is None:
            return  # a topic the viewer does not draw
        if topic in STREAMED and self._ingest_block(mission_id, topic, payload, view_id, source):
            return
        for message in messages_of(topic, payload):  # a block of the stream: each in turn
            self._ingest(mission_id, topic, model, message, view_id, source, replay)

    def _ingest_block(self, mission_id: str, topic: str, payload: bytes, view_id: str | None,
                      source: str) -> bool:
        """A block of states or clearances taken at once, read by the compiled reader
        (services.viewer.rows) when every line of it is a valid message the mission takes;
        False when nothing was taken (then each line goes through pydantic, the oracle)."""
        with self.lock:
            v = self.view(view_id or mission_id, mission_id, source)
            was = (v.status, len(v.problems), v.robot)
            if topic == "state":
                if v.robot is None:
                    return False
                states = stream_rows.state_rows(payload, mission_id, v.robot.base_lever)
                if states is None or not v.on_state_rows(states, self.clock()):
                    return False
            else:
                got = stream_rows.clearance_rows(payload, mission_id)
                if got is None or not v.on_clearance_rows(*got):
                    return False
            self._added(v, was)
            return True

    def _ingest(self, mission_id: str, topic: str, model: type[BaseModel], payload: bytes,
                view_id: str | None, source: str, replay: bool) -> None:
        with self.lock:
            v = self.view(view_id or mission_id, mission_id, source)
            if topic == "spec" and v.outcome is not None and source == "live":
                # The same id flown (or replayed) again after it ended: a new run, from scratch
                # (its states start at t = 0 again and it has an outcome of its own).
                del self.missions[v.view_id]
                v = self.view(view_id or mission_id, mission_id, source)
                for w in self._all():
                    if w.selected == v.view_id:
                        self._select(w, v.view_id, w.chosen)  # and the play head follows it live
            if replay:
                v.replay = True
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
            v.on_state(message, self.robots, self.clock())  # type: ignore[arg-type]
        elif topic == "clearance":
            v.on_clearance(message)  # type: ignore[arg-type]
        elif topic == "spec":
            v.on_spec(message, self.robots)  # type: ignore[arg-type]
        elif topic == "plan":
            v.on_plan(message, self.robots)  # type: ignore[arg-type]
        elif topic == "events":
            v.on_event(message)  # type: ignore[arg-type]
        elif topic == "summary":
            v.summary = message  # type: ignore[assignment]
        elif topic == "verdict":
            v.verdict = message  # type: ignore[assignment]
        elif topic == "coverage":
            v.coverage.add(message)  # type: ignore[arg-type]
        self._added(v, was)

    def _added(self, v: MissionView, was: tuple) -> None:
        """After a message (or a block) of `v`: the version bumped if what the GUI lists
        changed (`was`: status, problems, robot before), and a new live mission shown."""
        if (v.status, len(v.problems), v.robot) != was:
            self.version += 1
        if v.source != "live" or not v.streaming:
            return
        for w in self._all():
            if w.selected == v.view_id:
                continue
            current = self.missions.get(w.selected) if w.selected else None
            # A new live mission is shown when nothing else is going on: never while the one
            # shown still streams (two at once would flap), nor over one the user picked.
            if current is None or not (current.streaming or w.chosen):
                self._select(w, v.view_id, chosen=False)

    # ---- steering (GUI)

    def select(self, view_id: str, chosen: bool = True, watch: Watch | None = None) -> None:
        """Show `view_id` in `watch` (picked by hand unless `chosen` is False). The default's
        choice (a recording `flyalong view` or the API opens) is also shown by every browser
        that has not picked one by hand."""
        with self.lock:
            if view_id not in self.missions:
                return
            self._select(watch or self.default, view_id, chosen)
            if watch is None:
                for w in self.watches:
                    if not w.chosen:
                        self._select(w, view_id, chosen=False)

    def _select(self, w: Watch, view_id: str, chosen: bool) -> None:
        v = self.missions[view_id]
        w.selected, w.chosen = view_id, chosen
        span = v.span()
        w.playhead = Playhead(speed=w.playhead.speed)
        if not v.streaming and span is not None:
            w.playhead.start_replay(self.clock(), span[0])
        self.version += 1

    def set_world(self, name: str, watch: Watch | None = None) -> None:
        """Draw in `name`, one of WORLDS: LVLH (the mission's frame) or inertial."""
        if name not in WORLDS:
            raise ValueError(f"unknown world {name!r}: one of {', '.join(WORLDS)}")
        with self.lock:
            (watch or self.default).world = name

    def control(self, action: str, value: float | None = None, watch: Watch | None = None) -> None:
        """play, pause, live, seek (value: mission time), speed (value: factor)."""
        with self.lock:
            w = watch or self.default
            v = self.missions.get(w.selected) if w.selected else None
            span = v.span() if v is not None else None
            first, last = span if span is not None else (0.0, 0.0)
            now, ph = self.clock(), w.playhead
            if action == "play":
                ph.play(now, first, last)
            elif action == "pause":
                ph.pause(now, first, last)
            elif action == "live":
                ph.go_live()  # the newest state: of a mission over, its end (and it stays there)
            elif action == "seek" and value is not None:
                if ph.mode == "live":
                    ph.pause(now, first, last)
                ph.seek(value, now, first, last)
            elif action == "speed" and value is not None:
                ph.set_speed(value, now, first, last)
            else:
                raise ValueError(f"unknown control {action!r}")

    # ---- output

    def frame(self, watch: Watch | None = None) -> Frame:
        with self.lock:
            w = watch or self.default
            v = self.missions.get(w.selected) if w.selected else None
            ph = w.playhead
            if v is None:
                return Frame(None, 0.0, ph.mode, ph.speed, None)
            span = v.span()
            now = self.clock()
            if span is not None:
                ph.update(now, span[0], span[1], v.streaming)
                t = ph.time(now, span[0], span[1])
            else:
                t = 0.0
            f = Frame(v.view_id, t, ph.mode, ph.speed, span, streaming=v.streaming, world=w.world)
            world = World.of(v.plan, w.world)
            last = v.pace.last_wall()
            if v.streaming and last is not None and now - last < 1.0:  # not after they stop
                f.pace = v.pace.pace()
            if v.robot is not None and span is not None:
                f.robot = v.spec.robot if v.spec is not None else v.robot.name
                f.ee_frame = v.spec.ee_frame if v.spec is not None else "probe"
                if v.plan is not None and v.plan.robot == f.robot:
                    f.robot_digest = v.plan.robot_digest
                f.state = world.row(v.sample(t))
            if v.spec is not None and v.spec.target is not None:
                f.target_model = v.spec.target.model
                planned = v.plan.target if v.plan is not None else None
                if planned is not None and planned.model == f.target_model:
                    f.target_digest = planned.digest
                # A moving target where its state at t has it, at the time of that state.
                shown = v.sample(t)
                moved = v.target_at(t)
                position, rotation = moved if moved is not None else (
                    v.spec.target.pose.position, v.spec.target.pose.matrix())
                position, rotation = world.pose(position, rotation,
                                                float(shown[T]) if shown is not None else t)
                f.target_position = tuple(position.tolist())  # type: ignore[assignment]
                f.target_rotation = rotation
            if v.plan is not None and v.plan.coverage is not None:
                f.coverage = (v.view_id, v.coverage.count_at(t))
            c = v.clearance_at(t)
            if c is not None:
                colour = clearance_colour(float(c[C_DIST]), v.margin, bool(c[C_HIT]), bool(c[C_BELOW]))
                pa, pb = world.points(np.array([c[C_PA], c[C_PB]]), np.full(2, c[C_T]))
                f.clearance = (tuple(pa.tolist()), tuple(pb.tolist()), float(c[C_DIST]), colour,
                               v.pair_name(c))
            return f

    def coverage(self, view_id: str, t: float) -> tuple[Region | None, np.ndarray | None]:
        """The region of a mission's coverage and its colours by the looks at t (None: no
        whole update yet, the region grey); the region sampled once per mission, a target
        that does not load a problem of the mission's."""
        with self.lock:
            v = self.missions.get(view_id)
            if v is None:
                return None, None
            if not v.region_tried and v.plan is not None:
                v.region_tried = True
                try:
                    v.region = region_of(v.plan)
                except Exception as err:  # noqa: BLE001 - drawn without it, said why
                    v.problem("coverage", f"coverage: the region cannot be drawn: {err}")
                    self.version += 1
            if v.region is None:
                return None, None
            colours = v.coverage.colours_at(t)
            return v.region, colours

    def overlays(self, t: float, limit: int = 1500, watch: Watch | None = None) -> Overlays | None:
        with self.lock:
            w = watch or self.default
            v = self.missions.get(w.selected) if w.selected else None
            if v is None:
                return None
            world = World.of(v.plan, w.world)
            plan = v.plan
            path = np.zeros((0, 3)) if plan is None or not plan.path else world.points(
                plan.path, plan.path_times if len(plan.path_times) == len(plan.path) else 0.0)
            if v.states is None or v.states.count == 0:
                return Overlays(path, np.zeros((0, 3)), np.zeros((0, 3)), None, None)
            rows = v.states.until(t)
            now = v.sample(t)
            if now is not None and (len(rows) == 0 or rows[-1, T] < now[T]):
                rows = np.vstack([rows, now[None, :]])
            rows = thin(rows, limit)
            first = world.row(v.states.rows[0])
            now = world.row(now)
            return Overlays(path, world.points(rows[:, EE], rows[:, T]).copy(),
                            world.points(rows[:, BASE_COM], rows[:, T]).copy(),
                            np.concatenate([first[BASE_COM], first[BASE_Q]]),
                            now[COM].copy() if now is not None else None)

    def plots(self, limit: int = 600, watch: Watch | None = None) -> Plots | None:
        with self.lock:
            w = watch or self.default
            v = self.missions.get(w.selected) if w.selected else None
            if v is None or v.states is None or v.states.count == 0:
                return None
            rows = v.states.view()
            if v.states.last is not None and rows[-1, T] < v.states.last[T]:
                rows = np.vstack([rows, v.states.last[None, :]])
            rows = thin(rows, limit)
            q0 = v.states.rows[0, BASE_Q]
            # How far the base has turned since the start, about its own start axes.
            rpy = np.degrees(relative_rpy(q0, rows[:, BASE_Q]))
            angle = np.degrees(quaternion_angle(q0, rows[:, BASE_Q]))
            c = thin(v.clearances.view(), limit)
            robot = v.robot
            n = robot.joints if robot is not None else rows.shape[1] - Q
            out = Plots(rows[:, T].copy(), np.degrees(rows[:, Q:Q + n]), np.column_stack([rpy, angle]),
                        c[:, C_T].copy(), c[:, C_DIST] * 1e3, v.margin * 1e3)
            wheels = robot.wheel_columns if robot is not None else None
            from_goal = v.attitude_from_goal(rows)
            if wheels is not None and from_goal is not None:
                out.wheel_names = robot.wheel_names or tuple(f"wheel{i + 1}" for i in range(robot.wheels))
                out.wheel_rates = rows[:, wheels.rates].copy()
                out.attitude_error_deg = np.degrees(from_goal)
            return out

    def listing(self) -> list[MissionView]:
        """Missions for the GUI: the streaming ones first, then the most recent."""
        with self.lock:
            return sorted(self.missions.values(), key=lambda v: (not v.streaming, -v.last_activity))

    def memory(self) -> int:
        """Bytes held in histories (for the stats line and the memory test)."""
        with self.lock:
            return sum((v.states.nbytes if v.states is not None else 0) + v.clearances.nbytes
                       for v in self.missions.values())
