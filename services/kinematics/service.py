"""The kinematics service: a Plan in (…/plan: everything it needs), RobotStates out (…/state)
at the mission's rate and real-time factor, in blocks, each published once the collision
service has cleared it (the gate: flight.fly_blocks, gate.ClearanceGate), with its Clearances
(…/clearance); the next block is computed meanwhile. At the end the collision
verdict is asked for (a query on …/verdict), the outcome decided, and the MissionSummary
(…/summary) and the terminal event published. A cancel (…/cancel) stops a
flying mission within 0.5 s, a waiting one at once.

Up to MAX_MISSIONS fly at once; more wait their turn, `queued`, up to MAX_QUEUED (then `busy`).
A mission whose turn has come waits (`queued`, activity `waiting-for-checker`) while no
collision service is alive (services.kinematics.checker_wait); flying, it goes no faster than
the check (the gate's back-pressure), and what it waits for is told as its `activity`
(services.kinematics.activity).

With several kinematics instances each mission is flown by one (services.bus.share: claimed,
settled, then flown). Every instance keeps the plans of the missions in flight elsewhere: when
the instance flying one dies and its spec allows retries, the next instance in its ranking
claims the next attempt and flies it again from the start.
"""

from __future__ import annotations

import math
import threading
import time
from collections import OrderedDict, deque
from concurrent.futures import ThreadPoolExecutor

from services.bus import Bus, Link, Liveliness, Reach
from services.bus.assign import Decision
from services.bus.service import Service
from services.messages import (
    TERMINAL,
    Activity,
    CollisionSummary,
    DecodeError,
    MissionEvent,
    MissionSummary,
    Plan,
    VerdictQuery,
    decode,
    failure_of,
    mission_event,
)
from services.settings import Settings

from .activity import Activities
from .checker_wait import CHECKER_WAIT, CheckerWait
from .flight import SPAN, Checked, fly_blocks, outcome_event, running_event
from .gate import STUCK_WAIT, ClearanceGate
from .mailbox import Mailbox, Mailboxes
from .outcome import unchecked
from .simulation import Simulation

_SETTINGS = Settings.from_env()
MAX_MISSIONS = _SETTINGS.KINEMATICS_SLOTS  # flying at once
# Waiting for a slot; beyond, a plan is refused (`busy`) rather than held without end.
MAX_QUEUED = _SETTINGS.KINEMATICS_QUEUE
PLAN_MEMORY = 256  # plans of missions in flight (here or elsewhere) kept for a retry


class KinematicsService(Service):
    name = "kinematics"

    busy_wait, idle_wait = 0.01, 0.05

    def __init__(self, bus: Bus, stop: threading.Event, instance: str | None = None) -> None:
        super().__init__(bus, stop, instance)
        keys = bus.keys
        self.mail = Mailboxes(keys)  # the flights' own: read by their threads, not the loop
        for topic in ("verdict", "cancel"):
            bus.subscribe(keys.all_missions(topic), self.mail)  # type: ignore[arg-type]
        for topic in ("clearance", "progress"):
            bus.subscribe(keys.all_gates(topic), self.mail)  # type: ignore[arg-type]
        self.listen("plan", self.on_plan)
        self.listen("events", self.on_event)  # claims, and missions' ends
        bus.watch_services(self.inbox, service="collision")
        bus.watch_links(self.inbox)
        self.reach = Reach()
        self.linked = threading.Event()  # clear while cut off from the bus
        self.linked.set()
        self.lost_queued: list[str] = []  # missions dropped from the queue while cut off
        self.share_missions()
        self.plans: OrderedDict[str, Plan] = OrderedDict()  # missions not ended, any instance's
        self.settling: set[str] = set()  # claimed here, not settled yet
        self.attempts: dict[str, int] = {}  # the attempt flown here
        self.collision: set[str] = set()  # live collision instances
        self.queue: deque[Plan] = deque()
        self.announced: dict[str, Activity] = {}  # queued missions: the activity their event told
        self.checker_wait = CheckerWait(time.monotonic())
        self.pool = ThreadPoolExecutor(max_workers=MAX_MISSIONS, thread_name_prefix="mission")
        self.flying: set[str] = set()
        self.lock = threading.Lock()

    def busy(self) -> bool:
        return bool(self.settling)

    def tick(self, now: float) -> None:
        for mid in list(self.settling):
            self.consider(mid)
        self.start_what_fits()

    def close(self) -> None:
        self.mail.wake_all()
        self.pool.shutdown(wait=True, cancel_futures=True)
        for plan in self.queue:
            self.publish_event(plan.mission_id, "failed", reason="service-lost",
                               verdict="unchecked", detail="kinematics service stopped")

    def on_liveliness(self, item: Liveliness) -> None:
        if item.service == "collision":
            (self.collision.add if item.alive else self.collision.discard)(item.instance)
            self.checker_wait.seen = self.checker_wait.seen or item.alive
        else:
            self.on_member(item)

    def on_link(self, item: Link) -> None:
        """Cut off from the bus (every transport closed: a partition that outlasted the lease),
        this instance's token was dropped by the router, and the monitor ends every mission it
        held `failed: service-lost`. Missed meanwhile, that end would never reach it: so its
        flights stop here too, and each says the same end once the bus is back (the first
        terminal event is the outcome; a flight that went on would have published a second
        one, `completed`, and a summary contradicting the first)."""
        since = self.reach.cut_since
        change = self.reach.on(item, time.monotonic())
        if change == "cut":
            self.linked.clear()
            detail = f"{self.me} was cut off from the bus mid-flight"
            flying = self.mail.lose(detail)
            for plan in self.queue:
                self.lost_queued.append(plan.mission_id)
                self.attempts.pop(plan.mission_id, None)
            self.queue.clear()
            self.announced.clear()
            self.log(f"cut off from the bus: {len(flying)} flights stop and "
                     f"{len(self.lost_queued)} queued missions are dropped, each ended "
                     "service-lost once the bus is back")
        elif change == "back":
            self.log(f"on the bus again after {time.monotonic() - (since or 0.0):.1f} s")
            self.linked.set()
            for mid in self.lost_queued:
                self.publish_event(mid, "failed", reason="service-lost", verdict="unchecked",
                                   detail=f"{self.me} was cut off from the bus while the "
                                   "mission waited")
            self.lost_queued.clear()

    def on_member(self, item: Liveliness) -> None:
        """A kinematics instance came or went: a mission it was flying is flown again here if
        its spec allows another attempt and this instance is next in its ranking; a plan whose
        owner went before it claimed it is looked at again."""
        orphans = {o.mission_id: o for o in self.share.on_liveliness(item)}
        for mid in list(self.plans):
            orphan = orphans.get(mid)
            if orphan is not None:
                if orphan.attempt < orphan.attempts:
                    self.log(f"{item.instance} died flying attempt {orphan.attempt} of "
                             f"{orphan.attempts}", mid)
                    self.consider(mid)
            elif not self.share.assigner.claimants(mid):
                self.consider(mid)

    def consider(self, mid: str) -> None:
        """Queue the plan if the mission is this instance's (claimed and settled)."""
        plan = self.plans.get(mid)
        if plan is None:
            self.settling.discard(mid)
            return
        decision = self.share.decide(mid, 1 + plan.retries)
        if decision is Decision.WAIT:
            self.settling.add(mid)
            return
        self.settling.discard(mid)
        if decision is not Decision.GO or mid in self.attempts:
            return
        self.attempts[mid] = self.share.assigner.attempt(mid)
        if len(self.queue) >= MAX_QUEUED:
            self.publish_event(mid, "failed", reason="busy", verdict="unchecked",
                               detail=f"{MAX_MISSIONS} missions flying and {MAX_QUEUED} waiting "
                               "on this kinematics service: try again later")
            return
        self.queue.append(plan)

    def on_event(self, mid: str, e: MissionEvent) -> None:
        if e.kind in TERMINAL:
            self.plans.pop(mid, None)
            self.settling.discard(mid)
            if e.service != self.me:  # ended elsewhere: one outcome, so none from here
                self.drop_queued(mid)
                if self.mail.end(e):
                    self.log(f"{e.service} ended it {e.kind} ({e.reason}) while it flew here: the "
                             "flight stops, with no outcome of its own", mid)
            with self.lock:
                if mid not in self.flying:
                    self.attempts.pop(mid, None)

    def drop_queued(self, mid: str) -> None:
        for plan in [p for p in self.queue if p.mission_id == mid]:
            self.queue.remove(plan)
        self.announced.pop(mid, None)
        self.checker_wait.forget(mid)

    def on_plan(self, mid: str, payload: bytes) -> None:
        try:
            plan = decode(Plan, payload)
        except DecodeError as err:
            self.publish_event(mid, "failed", reason="invalid", verdict="unchecked", detail=f"plan: {err}")
            return
        if plan.mission_id != mid:
            self.publish_event(mid, "failed", reason="invalid", verdict="unchecked",
                               detail=f"plan: mission_id {plan.mission_id!r} does not match the key")
            return
        self.plans[mid] = plan
        while len(self.plans) > PLAN_MEMORY:
            self.plans.popitem(last=False)
        self.consider(mid)

    def start_what_fits(self) -> None:
        """Start what fits (with a collision service alive: checker_wait); end at once the
        waiting missions that were cancelled."""
        for plan in list(self.queue):
            request = self.mail.pending_cancel(plan.mission_id)
            if request is not None:
                self.queue.remove(plan)
                self.announced.pop(plan.mission_id, None)
                self.checker_wait.forget(plan.mission_id)
                self.mail.forget_cancel(plan.mission_id)
                self.publish_event(plan.mission_id, "cancelled", reason="cancelled", sim_time=0.0,
                                   verdict="unchecked", detail=_cancel_detail(request.requested_by,
                                                                              request.detail))
        now, alive = time.monotonic(), bool(self.collision)
        while self.queue:
            with self.lock:
                if len(self.flying) >= MAX_MISSIONS:
                    break
            plan = self.queue[0]
            turn = self.checker_wait.turn(plan.mission_id, alive, now)
            if not turn.fly:
                break  # in order: those behind wait for a collision service too
            with self.lock:
                self.queue.popleft()
                self.flying.add(plan.mission_id)
            self.announced.pop(plan.mission_id, None)
            self.checker_wait.forget(plan.mission_id)
            box = self.mail.open_for(plan.mission_id)
            self.pool.submit(self.fly, plan, box, turn.unchecked)
        # Whatever did not start now waits, and says for what (the monitor then knows that this
        # service holds it: no "nobody took it" for a mission in the queue).
        for place, plan in enumerate(self.queue, 1):
            mid = plan.mission_id
            # A mission's wait for a collision service starts when it is queued without one.
            if self.checker_wait.turn(mid, alive, now).fly:
                activity: Activity = "queued"
                detail = f"{place} of {len(self.queue)} waiting for one of {MAX_MISSIONS} slots"
            else:
                activity = "waiting-for-checker"
                detail = (f"{place} of {len(self.queue)} waiting for a collision service (none is "
                          f"alive): flown checked once one is, unchecked after {CHECKER_WAIT:g} s")
            if self.announced.get(mid) != activity:
                self.announced[mid] = activity
                self.publish_event(mid, "queued", detail=detail, activity=activity)

    def fly(self, plan: Plan, box: Mailbox, unchecked_why: str = "") -> None:
        """Fly one mission (on a pool thread); `unchecked_why`: it flies without a check, and why."""
        mid = plan.mission_id
        try:
            sim = Simulation(plan)
            keys = self.bus.keys
            running = running_event(plan, self.me, self.attempts.get(mid, 1), unchecked_why)
            self.bus.put(keys.mission(mid, "events"), running)

            def tell(activity: Activity, detail: str, sim_time: float | None) -> None:
                self.bus.put(keys.mission(mid, "events"), mission_event(
                    mid, "running", self.me, activity=activity, detail=detail, sim_time=sim_time,
                    attempt=running.attempt, attempts=running.attempts))

            to_check = self.bus.publisher(keys.gate(mid, "state"), express=True)
            states = self.bus.publisher(keys.mission(mid, "state"), express=True)
            clearances = self.bus.publisher(keys.mission(mid, "clearance"), express=True)
            gate = ClearanceGate(box, (lambda: False) if unchecked_why else (lambda: bool(self.collision)),
                                 lambda t: self.log(t, mid), to_check=to_check,
                                 activity=Activities(tell), stopping=self.stop.is_set)
            if unchecked_why:
                gate.opened = unchecked_why

            def out(cleared: list, checked: Checked) -> None:
                # The bytes the check saw, then the collision service's lines as they came: a
                # listener gets each block's states before their Clearances.
                if cleared:
                    states(b"\n".join(gate.sent[:len(cleared)]))
                if checked.lines:
                    clearances(b"\n".join(checked.lines))

            pace = Pacer(plan.realtime_factor, box.wake, self.stop)
            try:
                # The next block is computed while the collision service checks the last one.
                flown = fly_blocks(sim, out, gate, lambda: self.stopping(box), pace.wait_until,
                                   span=SPAN * plan.realtime_factor, lines=True)
            finally:
                for pub in (to_check, states, clearances):
                    pub.close()
            if box.ended is not None:
                return
            sim, contact = flown.sim, flown.contact  # a replay to the contact, if it was found ahead
            if box.lost is not None:  # said once it can be heard
                while not self.linked.wait(0.5) and not self.stop.is_set():
                    pass
                collision = unchecked(plan.safety_clearance, f"not asked: {box.lost}")
            else:
                collision = self.verdict(plan, sim, gate)
            summary = _why_unchecked(sim.summary(collision, contact), gate.opened)
            self.put(mid, "summary", summary)
            self.bus.put(self.bus.keys.mission(mid, "events"), outcome_event(summary, self.me))
        except Exception as err:  # one mission's bug must not stop the others
            self.log(f"crashed: {err!r}", mid)
            reason, detail = failure_of(err)
            self.publish_event(mid, "failed", reason=reason, detail=detail, verdict="unchecked")
        finally:
            self.mail.close(mid)
            with self.lock:
                self.flying.discard(mid)
                self.attempts.pop(mid, None)

    def stopping(self, box: Mailbox) -> tuple[str, str] | None:
        if box.ended is not None:
            return "service-lost", f"ended by {box.ended.service}"
        if box.lost is not None:
            return "service-lost", box.lost
        if box.cancel is not None:
            return "cancelled", _cancel_detail(box.cancel.requested_by, box.cancel.detail)
        if self.stop.is_set():
            return "service-lost", "kinematics service stopped"
        return None

    def verdict(self, plan: Plan, sim: Simulation, gate: ClearanceGate) -> CollisionSummary:
        """The collision service's verdict over the states flown: asked for at the end, and
        waited for as the gate waits (while the collision service lives and is heard from)."""
        margin = plan.safety_clearance
        if gate.box.verdict is not None:
            return gate.box.verdict
        if not gate.checking():
            return unchecked(margin, gate.opened or "no collision service was running")
        query = VerdictQuery(mission_id=plan.mission_id, states=sim.states_out,
                             last_seq=sim.steps)
        # The reply (or the verdict published before it) comes into the mission's mailbox.
        self.bus.request(self.bus.keys.mission(plan.mission_id, "verdict"), self.mail,  # type: ignore[arg-type]
                         timeout=STUCK_WAIT, message=query)
        got = gate.verdict()
        return got if isinstance(got, CollisionSummary) else unchecked(margin, f"no verdict: {got}")


def _why_unchecked(summary: MissionSummary, opened: str | None) -> MissionSummary:
    """An `unchecked` outcome says why the gate opened (the check's own detail counts what it
    saw)."""
    c = summary.collision
    if opened is None or summary.verdict != "unchecked" or opened in c.detail:
        return summary
    detail = f"{c.detail}; {opened}" if c.detail else opened
    return summary.model_copy(update={"collision": c.model_copy(update={"detail": detail})})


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
