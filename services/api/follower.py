"""The bus -> database ingestion: every mission's events, summary and verdict (and specs that
other clients publish) go into the database, numbered; the latest states go to the live
streams. It also keeps the API's promises on the bus: a spec is published again until the
planner answers it (judged once all that was heard is read, so never after the mission's end),
a cancel request until the mission ends, and after a restart every mission the database says
is not over is reconciled (what its recording holds is taken in first).

Zenoh callbacks only enqueue (or store the latest state); all the work is on this thread.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from services.bus import Bus, Inbox, Liveliness, Received
from services.messages import (
    CancelRequest,
    CollisionSummary,
    DecodeError,
    MissionEvent,
    MissionSpec,
    MissionSummary,
    decode,
    encode,
    mission_event,
)

from . import artifacts, lifecycle
from .live import EventHub, LatestStates
from .models import Mission
from .store import UNAVAILABLE, Store

RESEND = 2.0  # s without an answer before a spec or a cancel request goes out again
RESEND_BATCH = 50  # specs sent again per tick at most (a backlog must not flood the bus)
DATABASE_RETRY = 0.5  # s between tries while the database does not answer
ARTIFACT_WAIT = 60.0  # s after its end that a mission's recording is looked for
# s a flown mission's outcome may wait for its summary: published just before it, it can
# still arrive just after (another subscription), and a client that sees the end expects it.
SUMMARY_WAIT = 2.0
LIVELINESS_SETTLE = 1.0  # s for the liveliness of every running service to reach a new session
# s a holder may stay unseen after a restart before its mission is declared lost: a peer that
# the restarted API listens for may take a few seconds to connect again.
LOST_GRACE = 5.0
OWN_ECHO = 30.0  # s within which this process's own spec comes back to it (the bus is local)


@dataclass
class Counters:
    events: int = 0
    duplicates: int = 0
    unknown: int = 0
    specs_sent: int = 0
    cancels_sent: int = 0
    backfilled: int = 0
    lost: int = 0


@dataclass
class Follower:
    bus: Bus
    store: Store
    states: LatestStates
    hub: EventHub
    recordings: Path
    me: str  # "api/<instance>"
    log: Callable[[str], None] = lambda _text: None
    inbox: Inbox = field(default_factory=Inbox)
    alive: dict[str, set[str]] = field(default_factory=dict)
    counters: Counters = field(default_factory=Counters)
    reconciled: threading.Event = field(default_factory=threading.Event)
    clearances: LatestStates = field(default_factory=LatestStates)  # the latest Clearance per mission
    coverage: LatestStates = field(default_factory=LatestStates)  # the latest CoverageUpdate per mission

    def __post_init__(self) -> None:
        keys = self.bus.keys
        self._sent: dict[str, float] = {}  # mission -> monotonic time its spec last went out
        self._cancel_sent: dict[str, float] = {}
        self._artifacts_due: dict[str, float] = {}
        self._suspects: dict[str, float] = {}  # mission -> when its unseen holder counts as gone
        self._held: dict[str, tuple[float, list[MissionEvent]]] = {}  # outcomes awaiting summaries
        # When this process published each spec not heard back yet: heard, it is this API's own
        # (its mission stored before), never the mission flown again by someone else, however
        # late it comes (after the mission was cancelled here, say).
        self._own: dict[str, list[float]] = {}
        self._own_lock = threading.Lock()
        for topic in ("spec", "events", "summary", "verdict"):
            self.bus.subscribe(keys.all_missions(topic), self.inbox)
        self.bus.watch_services(self.inbox)

        def on_state(key: str, payload: bytes) -> None:  # Zenoh's thread: store it, nothing else
            self.states.offer(key.rsplit("/", 2)[-2], payload)

        self._state_sub = self.bus.on_sample(keys.all_missions("state"), on_state)

        def on_clearance(key: str, payload: bytes) -> None:  # as on_state: the dashboard plots it live
            self.clearances.offer(key.rsplit("/", 2)[-2], payload)

        self._clearance_sub = self.bus.on_sample(keys.all_missions("clearance"), on_clearance)

        def on_coverage(key: str, payload: bytes) -> None:  # its figures so far, on the mission page
            self.coverage.offer(key.rsplit("/", 2)[-2], payload)

        self._coverage_sub = self.bus.on_sample(keys.all_missions("coverage"), on_coverage)

    # --- what the HTTP side calls ---------------------------------------------------------

    def publish_spec(self, spec: MissionSpec | dict, mission_id: str) -> None:
        payload = encode(spec) if isinstance(spec, MissionSpec) else encode(MissionSpec.model_validate(spec))
        self._sent[mission_id] = time.monotonic()
        with self._own_lock:
            self._own.setdefault(mission_id, []).append(time.monotonic())
        self.bus.put(self.bus.keys.mission(mission_id, "spec"), payload)
        self.counters.specs_sent += 1

    def publish_cancel(self, mission_id: str, detail: str = "") -> None:
        self._cancel_sent[mission_id] = time.monotonic()
        self.bus.put(self.bus.keys.mission(mission_id, "cancel"),
                     CancelRequest(mission_id=mission_id, requested_by=self.me, wall_time=time.time(),
                                   detail=detail))
        self.counters.cancels_sent += 1

    def end(self, mission_id: str, kind: str, reason: str | None, detail: str,
            sim_time: float | None = None) -> None:
        """End a mission from here (nobody else can): on the bus, for everyone, and stored."""
        e = mission_event(mission_id, kind, self.me, reason=reason, detail=detail, sim_time=sim_time,
                          verdict="unchecked")
        try:
            self.bus.put(self.bus.keys.mission(mission_id, "events"), e)
        finally:
            self.ingest(e)

    def services(self) -> dict[str, list[str]]:
        return {s: sorted(i) for s, i in sorted(self.alive.items()) if i}

    # --- the thread -----------------------------------------------------------------------

    def run(self, stop: threading.Event) -> None:
        try:
            self.reconcile(stop)
        except Exception as err:  # noqa: BLE001 - the API serves on; the log says why
            self.log(f"reconciling after start failed: {err!r}")
        finally:
            self.reconciled.set()
        next_tick = 0.0
        retry: object | None = None  # the message the database could not take: tried again first
        down_since: float | None = None
        while not stop.is_set():
            item, retry = (retry, None) if retry is not None else \
                (self.inbox.get(timeout=0.05 if self._held else 0.1), None)
            try:
                if item is not None:
                    self.handle(item)
                self.release_held()
                if time.monotonic() >= next_tick:
                    next_tick = time.monotonic() + 0.5
                    self.tick()
            except UNAVAILABLE as err:
                # Kept, not lost: the rest waits in the inbox meanwhile, in its order.
                retry = item
                if down_since is None:
                    down_since = time.monotonic()
                    self.log(f"follower: the database is unavailable ({type(err).__name__}); "
                             "the bus's messages wait until it answers")
                stop.wait(DATABASE_RETRY)
                continue
            except Exception as err:  # noqa: BLE001 - one bad message
                self.log(f"follower: {err!r}")
            if down_since is not None:
                self.log(f"follower: the database answers again after "
                         f"{time.monotonic() - down_since:.1f} s; nothing was lost")
                down_since = None

    def close(self) -> None:
        self._state_sub.undeclare()
        self._clearance_sub.undeclare()
        self._coverage_sub.undeclare()

    def handle(self, item: object) -> None:
        if isinstance(item, Liveliness):
            group = self.alive.setdefault(item.service, set())
            (group.add if item.alive else group.discard)(item.instance)
            if item.service == "planner" and item.alive:
                self._sent.clear()  # a planner appeared: what waits goes out at the next tick
            return
        if not isinstance(item, Received):
            return
        parsed = self.bus.keys.parse_mission(item.key)
        if parsed is None:
            return
        mission_id, topic = parsed
        try:
            if topic == "events":
                e = decode(MissionEvent, item.payload)
                if mission_id in self._held or self.awaits_summary(e):
                    deadline = self._held.get(mission_id, (time.monotonic() + SUMMARY_WAIT, []))[0]
                    self._held[mission_id] = (deadline, [*self._held.get(mission_id, (0, []))[1], e])
                else:
                    self.ingest(e)
            elif topic == "summary":
                summary = decode(MissionSummary, item.payload)
                if self.store.record_summary(summary):
                    self.hub.notify(mission_id)
                self.release_held(mission_id)
            elif topic == "verdict":
                if self.store.record_verdict(mission_id, decode(CollisionSummary, item.payload)):
                    self.hub.notify(mission_id)
            elif topic == "spec":
                if self.heard_own(mission_id):
                    return  # its mission is stored, waiting for a planner: nothing to learn
                spec = decode(MissionSpec, item.payload)
                if spec.id != mission_id:
                    return
                self.end_orphan(mission_id)
                recorded = self.store.record_spec(spec)
                if recorded == "new":
                    self.log(f"{mission_id}: submitted on the bus by another client; recorded")
                elif recorded is not None:  # it had ended: what was kept of that run goes with it
                    self.log(f"{mission_id}: submitted on the bus again after it ended "
                             f"({recorded}); followed as a new run")
                    self.forget_run(mission_id)
                if recorded is not None:
                    self.hub.notify(mission_id)
        except DecodeError:
            return  # the planner reports bad specs; bad events are nobody's outcome

    def heard_own(self, mission_id: str) -> bool:
        """A spec heard is one this process published (OWN_ECHO at most before)."""
        now = time.monotonic()
        with self._own_lock:
            sent = [t for t in self._own.pop(mission_id, []) if now - t < OWN_ECHO]
            if sent[1:]:
                self._own[mission_id] = sent[1:]
            return bool(sent)

    def forget_run(self, mission_id: str) -> None:
        """What this follower keeps of a mission's run (its held events, live series, a search
        for its files), when the mission starts over."""
        self._held.pop(mission_id, None)
        self._artifacts_due.pop(mission_id, None)
        self._sent.pop(mission_id, None)
        self._cancel_sent.pop(mission_id, None)
        self._suspects.pop(mission_id, None)
        self.states.forget(mission_id)
        self.clearances.forget(mission_id)
        self.coverage.forget(mission_id)

    def awaits_summary(self, e: MissionEvent) -> bool:
        """A terminal event of a mission that flew, whose summary has not come yet."""
        if e.kind not in lifecycle.TERMINAL:
            return False
        m = self.store.get(e.mission_id)
        return m is not None and m.status == "running" and m.summary is None

    def release_held(self, mission_id: str | None = None) -> None:
        now = time.monotonic()
        for mid, (deadline, events) in list(self._held.items()):
            if mid == mission_id or now >= deadline:
                for e in events:
                    self.ingest(e)  # (stored twice is stored once: the store drops duplicates)
                del self._held[mid]  # only once every one is stored

    def ingest(self, e: MissionEvent) -> None:
        if e.kind == "artifacts-ready":  # its files among the artifacts before anyone sees it
            self.locate(e.mission_id, final=True)
            self._artifacts_due.pop(e.mission_id, None)
        recorded = self.store.record_event(e)
        if recorded.seq is None:
            if self.store.get(e.mission_id) is None:
                self.counters.unknown += 1
            else:
                self.counters.duplicates += 1
            return
        self.counters.events += 1
        self._sent.pop(e.mission_id, None)
        if recorded.step is not None and recorded.step.ended:
            self.states.forget(e.mission_id)
            self.clearances.forget(e.mission_id)
            self.coverage.forget(e.mission_id)
            self._cancel_sent.pop(e.mission_id, None)
            self._artifacts_due[e.mission_id] = time.monotonic() + ARTIFACT_WAIT
        self.hub.notify(e.mission_id)

    def tick(self) -> None:
        now = time.monotonic()
        # Only with nothing left to read: a spec's answer (or the mission's whole life, when
        # this thread lags behind a burst) may wait in the inbox, and a spec sent again after
        # the mission ended is a new submission to the planner: flown a second time.
        if self.alive.get("planner") and self.inbox.empty():  # nobody to hear it otherwise
            due = [m for m in self.store.unacknowledged()
                   if m.status == "submitted" and now - self._sent.get(m.id, 0.0) >= RESEND]
            for m in due[:RESEND_BATCH]:
                self.publish_spec(m.spec, m.id)
        for m in self.store.cancelling():
            if now - self._cancel_sent.get(m.id, 0.0) >= RESEND:
                self.publish_cancel(m.id, "cancel requested through the API (sent again)")
        for mission_id, deadline in list(self._suspects.items()):
            if now >= deadline:
                del self._suspects[mission_id]
                self.judge(mission_id)
        for mission_id, deadline in list(self._artifacts_due.items()):
            if self.locate(mission_id, final=True) or now > deadline:
                del self._artifacts_due[mission_id]

    def locate(self, mission_id: str, final: bool = False) -> bool:
        """Note the mission's recording and text log among its artifacts once the recorder has
        closed them; True once the recording is finished (final) or found at all."""
        m = self.store.get(mission_id)
        if m is None:
            return True
        path = artifacts.find_recording(self.recordings, mission_id, m.created)
        if path is None:
            return False
        done = artifacts.finished(path)
        if done:  # offered once closed: the mission's artifacts list only what is served whole
            self.store.set_artifact(mission_id, "recording", str(path), artifacts.MEDIA["recording"],
                                    path.stat().st_size)
            csv = artifacts.text_log_of(path)
            if csv.is_file():
                self.store.set_artifact(mission_id, "states.csv", str(csv),
                                        artifacts.MEDIA["states.csv"], csv.stat().st_size)
        return done or not final

    # --- after a restart ------------------------------------------------------------------

    def reconcile(self, stop: threading.Event) -> None:
        unfinished = self.store.unfinished()
        if not unfinished:
            return
        # Liveliness history arrives through the inbox like any change: take it in first.
        settle = time.monotonic() + LIVELINESS_SETTLE
        deferred = []
        while time.monotonic() < settle and not stop.is_set():
            item = self.inbox.get(timeout=0.05)
            if isinstance(item, Liveliness):
                self.handle(item)
            elif item is not None:
                deferred.append(item)
        alive = self.live_holders()
        for m in unfinished:
            self.backfill(m.id, m.created)
        for item in deferred:  # heard while settling: after what the recordings held
            self.handle(item)
        for m in self.store.unfinished():
            action = lifecycle.reconcile(lifecycle.Progress(m.status, m.holder, m.reason, m.detail,
                                                            m.verdict, m.sim_time),
                                         m.acknowledged, alive)
            if action == "republish" and m.origin == "api":
                self.publish_spec(m.spec, m.id)
            elif action == "lost":
                self._suspects[m.id] = time.monotonic() + LOST_GRACE
            if action != "lost" and m.cancel_requested is not None:
                self.publish_cancel(m.id, "cancel requested through the API (sent again after a restart)")

    def live_holders(self) -> set[str]:
        """The "service/instance" of every instance whose token the API sees."""
        return {f"{s}/{i}" for s, group in self.alive.items() for i in group}

    def holder_gone(self, m: Mission) -> bool:
        """The database says the mission is under way, with a holder no longer running."""
        progress = lifecycle.Progress(m.status, m.holder, m.reason, m.detail, m.verdict, m.sim_time)
        return m.status in lifecycle.ACTIVE and \
            lifecycle.reconcile(progress, m.acknowledged, self.live_holders()) == "lost"

    @staticmethod
    def lost_detail(m: Mission) -> str:
        return (f"{m.holder} is no longer running: the mission was {m.status} when the API last "
                "heard of it (the API restarted)")

    def judge(self, mission_id: str) -> None:
        """A mission whose holder was not seen after a restart: lost, unless it showed up."""
        m = self.store.get(mission_id)
        if m is None or m.status not in lifecycle.ACTIVE:
            return
        if not self.holder_gone(m):
            if m.cancel_requested is not None:
                self.publish_cancel(m.id, "cancel requested through the API (sent again after a restart)")
            return
        self.counters.lost += 1
        self.log(f"{m.id}: {m.holder} is gone since the API last heard of the mission")
        self.end(m.id, "failed", "service-lost", self.lost_detail(m), m.sim_time)

    def end_orphan(self, mission_id: str) -> None:
        """A spec heard for a mission whose holder is gone (`make up` again after a stop in
        flight): that run is over, lost, and the spec starts the next. The end is stored, not
        published: on the bus it would name the same id as the new run and stop its flight."""
        m = self.store.get(mission_id)
        if m is None or not self.holder_gone(m):
            return
        self._suspects.pop(mission_id, None)
        self.counters.lost += 1
        self.log(f"{m.id}: flown again while the database still had it {m.status} on {m.holder}, "
                 "which is gone: that run ends lost")
        self.ingest(mission_event(m.id, "failed", self.me, reason="service-lost",
                                  detail=self.lost_detail(m), sim_time=m.sim_time, verdict="unchecked"))

    def backfill(self, mission_id: str, created) -> None:
        """Take in what the mission's recording holds (events missed while the API was down)."""
        path = artifacts.find_recording(self.recordings, mission_id, created)
        if path is None:
            return
        before = self.counters.events
        for topic, payload in artifacts.outcome_messages(path):
            self.handle(Received(self.bus.keys.mission(mission_id, topic), payload))
        self.counters.backfilled += self.counters.events - before
        if self.counters.events > before:
            self.log(f"{mission_id}: {self.counters.events - before} events taken from {path.name}")
