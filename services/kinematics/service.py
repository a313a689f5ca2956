"""The kinematics service: a Plan in (…/plan: everything it needs), RobotStates out (…/state)
at the mission's rate and real-time factor, each waiting for its Clearance (the gate); at the
end the collision verdict is asked for (a query on …/verdict), the outcome decided, and the
MissionSummary (…/summary) and the terminal event published. A cancel (…/cancel) stops a
flying mission within 0.5 s, a waiting one at once.

Up to MAX_MISSIONS fly at once; more wait their turn, `queued`, up to MAX_QUEUED (then `busy`).
"""

from __future__ import annotations

import math
import os
import threading
import time
from collections import deque
from concurrent.futures import ThreadPoolExecutor

from services.bus import Bus, Liveliness, Received
from services.bus.runner import Service, log
from services.messages import (
    CollisionSummary,
    DecodeError,
    Plan,
    VerdictQuery,
    decode,
    failure_of,
)

from .flight import fly, outcome_event, running_event
from .gate import ClearanceGate
from .mailbox import Mailbox, Mailboxes
from .outcome import unchecked
from .simulation import Simulation

MAX_MISSIONS = int(os.environ.get("FLYALONG_KINEMATICS_SLOTS", 4))  # flying at once
# Waiting for a slot; beyond, a plan is refused (`busy`) rather than held without end.
MAX_QUEUED = int(os.environ.get("FLYALONG_KINEMATICS_QUEUE", 64))
VERDICT_WAIT = 3.0  # s for the collision service's answer at the end


class KinematicsService(Service):
    name = "kinematics"

    def __init__(self, bus: Bus, stop: threading.Event, instance: str | None = None) -> None:
        super().__init__(bus, stop, instance)
        keys = bus.keys
        self.mail = Mailboxes(keys)
        for topic in ("clearance", "verdict", "cancel"):
            bus.subscribe(keys.all_missions(topic), self.mail)  # type: ignore[arg-type]
        self.inbox = bus.subscribe(keys.all_missions("plan"))
        bus.watch_services(self.inbox, service="collision")
        self.collision: set[str] = set()  # live collision instances
        self.queue: deque[Plan] = deque()
        self.announced: set[str] = set()  # queued missions whose `queued` event is out
        self.pool = ThreadPoolExecutor(max_workers=MAX_MISSIONS, thread_name_prefix="mission")
        self.flying: set[str] = set()
        self.lock = threading.Lock()

    def run(self) -> None:
        try:
            while not self.stop.is_set():
                item = self.inbox.get(timeout=0.05)
                try:
                    if isinstance(item, Received):
                        self.receive(item)
                    elif isinstance(item, Liveliness):
                        (self.collision.add if item.alive else self.collision.discard)(item.instance)
                    self.dispatch()
                except Exception as err:  # noqa: BLE001 - a bug must not take the service down
                    log(self.name, f"{getattr(item, 'key', 'dispatch')}: {err!r}")
        finally:
            self.mail.wake_all()
            self.pool.shutdown(wait=True, cancel_futures=True)
            for plan in self.queue:
                self.publish_event(plan.mission_id, "failed", reason="service-lost",
                                   verdict="unchecked", detail="kinematics service stopped")

    def receive(self, item: Received) -> None:
        parsed = self.bus.keys.parse_mission(item.key)
        if parsed is None:
            return
        mid = parsed[0]
        try:
            plan = decode(Plan, item.payload)
        except DecodeError as err:
            self.publish_event(mid, "failed", reason="invalid", verdict="unchecked", detail=f"plan: {err}")
            return
        if plan.mission_id != mid:
            self.publish_event(mid, "failed", reason="invalid", verdict="unchecked",
                               detail=f"plan: mission_id {plan.mission_id!r} does not match the key")
            return
        if len(self.queue) >= MAX_QUEUED:
            self.publish_event(mid, "failed", reason="busy", verdict="unchecked",
                               detail=f"{MAX_MISSIONS} missions flying and {MAX_QUEUED} waiting "
                               "on this kinematics service: try again later")
            return
        self.queue.append(plan)

    def dispatch(self) -> None:
        """Start what fits; end at once the waiting missions that were cancelled."""
        for plan in list(self.queue):
            request = self.mail.pending_cancel(plan.mission_id)
            if request is not None:
                self.queue.remove(plan)
                self.announced.discard(plan.mission_id)
                self.mail.forget_cancel(plan.mission_id)
                self.publish_event(plan.mission_id, "cancelled", reason="cancelled", sim_time=0.0,
                                   verdict="unchecked", detail=_cancel_detail(request.requested_by,
                                                                              request.detail))
        while self.queue:
            with self.lock:
                if len(self.flying) >= MAX_MISSIONS:
                    break
                plan = self.queue.popleft()
                self.flying.add(plan.mission_id)
            self.announced.discard(plan.mission_id)
            box = self.mail.open_for(plan.mission_id)
            self.pool.submit(self.fly, plan, box)
        # Whatever did not get a slot now waits, and says so (the monitor then knows that this
        # service holds it: no "nobody took it" for a mission in the queue).
        for place, plan in enumerate(self.queue, 1):
            if plan.mission_id not in self.announced:
                self.announced.add(plan.mission_id)
                self.publish_event(plan.mission_id, "queued",
                                   detail=f"{place} of {len(self.queue)} waiting for one of "
                                   f"{MAX_MISSIONS} slots")

    def fly(self, plan: Plan, box: Mailbox) -> None:
        mid = plan.mission_id
        try:
            sim = Simulation(plan)
            self.bus.put(self.bus.keys.mission(mid, "events"), running_event(plan, self.me))
            gate = ClearanceGate(box, lambda: bool(self.collision), lambda t: log(self.name, t))
            publish = self.bus.publisher(self.bus.keys.mission(mid, "state"), express=True)
            pace = Pacer(plan.realtime_factor, box.wake, self.stop)
            try:
                contact = fly(sim, publish, gate, lambda: self.stopping(box), pace.wait_until)
            finally:
                publish.close()
            collision = self.verdict(plan, sim, gate)
            summary = sim.summary(collision, contact)
            self.put(mid, "summary", summary)
            self.bus.put(self.bus.keys.mission(mid, "events"), outcome_event(summary, self.me))
        except Exception as err:  # one mission's bug must not stop the others
            log(self.name, f"{mid}: crashed: {err!r}")
            reason, detail = failure_of(err)
            self.publish_event(mid, "failed", reason=reason, detail=detail, verdict="unchecked")
        finally:
            self.mail.close(mid)
            with self.lock:
                self.flying.discard(mid)

    def stopping(self, box: Mailbox) -> tuple[str, str] | None:
        if box.cancel is not None:
            return "cancelled", _cancel_detail(box.cancel.requested_by, box.cancel.detail)
        if self.stop.is_set():
            return "service-lost", "kinematics service stopped"
        return None

    def verdict(self, plan: Plan, sim: Simulation, gate: ClearanceGate) -> CollisionSummary:
        """The collision service's verdict over the states flown (asked for, at the end)."""
        margin = plan.safety_clearance
        if gate.box.verdict is not None:
            return gate.box.verdict
        if not self.collision:
            return unchecked(margin, "no collision service was running")
        query = VerdictQuery(mission_id=plan.mission_id, states=sim.states_out,
                             last_seq=sim.steps)
        for payload in self.bus.ask(self.bus.keys.mission(plan.mission_id, "verdict"), query,
                                    VERDICT_WAIT):
            try:
                return decode(CollisionSummary, payload)
            except DecodeError:
                continue
        return unchecked(margin, f"the collision service gave no verdict within {VERDICT_WAIT:g} s")


def _cancel_detail(who: str, why: str) -> str:
    return "cancelled" + (f" by {who}" if who else "") + (f": {why}" if why else "")


class Pacer:
    """Holds a stream to simulated time × 1/factor of wall time (inf: no waiting); a wait ends
    early when the mission is woken (a cancel) or the service stops."""

    def __init__(self, factor: float, wake: threading.Event, stop: threading.Event) -> None:
        self.factor = factor
        self.wake, self.stop = wake, stop
        self.start = time.monotonic()

    def wait_until(self, sim_time: float) -> None:
        if math.isinf(self.factor):
            return
        while not (self.wake.is_set() or self.stop.is_set()):
            delay = self.start + sim_time / self.factor - time.monotonic()
            if delay <= 0:
                return
            self.wake.wait(min(delay, 0.1))  # the stop flag is looked at every 0.1 s
