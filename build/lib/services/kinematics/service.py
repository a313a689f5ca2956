"""The kinematics service: a Plan in (…/plan, with its …/spec), RobotStates out (…/state) at
the mission's rate and real-time factor, the MissionSummary (…/summary) at the end."""

from __future__ import annotations

import math
import threading
import time
from collections import OrderedDict
from concurrent.futures import ThreadPoolExecutor

from services.bus import Bus, DecodeError, Received, decode
from services.bus.runner import Service, log
from services.messages import MissionSpec, Plan
from services.planner.plan import initial_base, initial_joints
from services.robot import load_robot

from .simulation import Simulation

SPEC_WAIT = 5.0  # s a plan may wait for its spec (they travel different paths)
MAX_MISSIONS = 4  # at once; more wait their turn


class KinematicsService(Service):
    name = "kinematics"

    def __init__(self, bus: Bus, stop: threading.Event, instance: str | None = None) -> None:
        super().__init__(bus, stop, instance)
        self.specs: OrderedDict[str, MissionSpec] = OrderedDict()
        self.pending: list[tuple[float, Plan]] = []
        self.inbox = bus.subscribe(bus.keys.all_missions("spec"))
        bus.subscribe(bus.keys.all_missions("plan"), self.inbox)
        self.pool = ThreadPoolExecutor(max_workers=MAX_MISSIONS, thread_name_prefix="mission")
        self.running: set[str] = set()
        self.lock = threading.Lock()

    def run(self) -> None:
        try:
            while not self.stop.is_set():
                item = self.inbox.get(timeout=0.1)
                if item is not None:
                    self.receive(item)
                self.start_ready()
        finally:
            self.pool.shutdown(wait=True, cancel_futures=True)

    def receive(self, item: Received) -> None:
        parsed = self.bus.keys.parse_mission(item.key)
        if parsed is None:
            return
        mission_id, topic = parsed
        if topic == "spec":
            try:
                spec = decode(MissionSpec, item.payload)
            except DecodeError:
                return  # the planner reports bad specs
            self.specs[mission_id] = spec
            while len(self.specs) > 256:
                self.specs.popitem(last=False)
        else:
            try:
                plan = decode(Plan, item.payload)
            except DecodeError as err:
                self.publish_event(mission_id, "failed", reason="invalid", detail=f"plan: {err}")
                return
            self.pending.append((time.monotonic(), plan))

    def start_ready(self) -> None:
        now = time.monotonic()
        keep = []
        for since, plan in self.pending:
            spec = self.specs.get(plan.mission_id)
            if spec is not None:
                with self.lock:
                    self.running.add(plan.mission_id)
                self.pool.submit(self.fly, spec, plan)
            elif now - since > SPEC_WAIT:
                self.publish_event(plan.mission_id, "failed", reason="invalid",
                                   detail="a plan arrived but its spec never did")
            else:
                keep.append((since, plan))
        self.pending = keep

    def fly(self, spec: MissionSpec, plan: Plan) -> None:
        mid = spec.id
        try:
            robot = load_robot(spec.robot, spec.ee_frame)
            sim = Simulation(robot, plan, spec.control, initial_base(spec),
                             initial_joints(spec, robot), spec.state_rate_hz)
            self.publish_event(mid, "running", sim_time=0.0,
                               detail=f"{plan.duration:.3f} s at real-time factor {spec.realtime_factor:g}")
            if not self.stream(sim, spec):
                return
            summary = sim.summary()
            self.put(mid, "summary", summary)
            if summary.failure is None:
                self.publish_event(mid, "completed", sim_time=summary.duration,
                                   detail=f"max tracking error {summary.max_err_pos * 1e3:.3g} mm")
            else:
                f = summary.failure
                self.publish_event(mid, "failed", reason=f.reason, sim_time=f.time, detail=f.detail)
        except Exception as err:  # one mission's bug must not stop the others
            log(self.name, f"{mid}: crashed: {err!r}")
            self.publish_event(mid, "failed", reason="internal", detail=repr(err))
        finally:
            with self.lock:
                self.running.discard(mid)


    def stream(self, sim: Simulation, spec: MissionSpec) -> bool:
        """Publish the states, paced; False if the service is stopping (reported)."""
        publish = self.bus.publisher(self.bus.keys.mission(spec.id, "state"))
        pace = Pacer(spec.realtime_factor)
        try:
            for state in sim.states():
                if self.stop.is_set():
                    self.publish_event(spec.id, "failed", reason="service-lost", sim_time=state.t,
                                       detail="kinematics service stopped")
                    return False
                pace.wait_until(state.t, self.stop)
                publish(state)
            return True
        finally:
            publish.close()


class Pacer:
    """Holds a stream to simulated time × 1/factor of wall time (inf: no waiting)."""

    def __init__(self, factor: float) -> None:
        self.factor = factor
        self.start = time.monotonic()

    def wait_until(self, sim_time: float, stop: threading.Event) -> None:
        if math.isinf(self.factor):
            return
        delay = self.start + sim_time / self.factor - time.monotonic()
        if delay > 0:
            stop.wait(delay)
