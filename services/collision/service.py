"""The collision service: the Plan (…/plan: the models by name and digest) in, and the blocks of
RobotStates the kinematics is about to publish (gate/<id>/state); their Clearances back
(gate/<id>/clearance, one payload a block, ending at the first state in contact), and the
CollisionSummary (…/verdict) when the kinematics asks for it at the end of the flight (a query
on …/verdict) or another service ended the mission. The kinematics publishes the states that
cleared and these Clearances.

One thread does the work; the Zenoh callbacks only queue (services.bus.Inbox). A state is
~0.1 ms of work here (bench/collision.py): one core keeps up with a 1 kHz stream. When it falls
behind (messages wait in its inbox), it says so about once a second for each mission it holds
that got no Clearances meanwhile (CheckProgress on gate/<id>/progress): the kinematics' gate
waits for a check that progresses, and gives up only on one that is gone or silent.

With several collision instances each mission is checked by one (services.bus.share): the
first message of a mission makes its owner claim it; what comes while the claim settles is
held, then checked (or dropped, if another instance's). Only the owner answers its verdict
query. A mission flown again (a retry: the kinematics' claim of attempt 2) is checked afresh.
"""

from __future__ import annotations

import threading
import time
from collections import OrderedDict, deque

import zenoh

from services.bus import Bus, Publisher
from services.bus.service import Service
from services.bus.share import Held
from services.messages import (
    TERMINAL,
    CheckProgress,
    CollisionSummary,
    DecodeError,
    MissionEvent,
    Plan,
    RobotState,
    VerdictQuery,
    decode,
    encode,
    lines,
)

from .checker import ClearanceLine, Configuration, configuration_of, configurations_of
from .stream import MissionWatch

FINISHED_MEMORY = 1024  # ids whose verdict is out: their late messages are ignored


class CollisionService(Service):
    name = "collision"
    idle_wait = 0.02  # verdicts fall due by time too (answer_and_finish)

    def __init__(self, bus: Bus, stop: threading.Event, instance: str | None = None) -> None:
        super().__init__(bus, stop, instance)
        self.listen("plan", lambda mid, payload: self.settling.add(mid, (mid, "plan", payload)))
        self.listen("events", self.on_event)
        self.listen("state", lambda mid, payload: self.settling.add(mid, (mid, "state", payload)),
                    space="gate")
        self.answer("verdict", self.on_query)
        self.watches: OrderedDict[str, MissionWatch] = OrderedDict()
        self.held: dict[str, list[zenoh.Query]] = {}  # verdict queries not yet answerable
        self.publishers: dict[str, Publisher] = {}
        self.finished: deque[str] = deque(maxlen=FINISHED_MEMORY)
        self.bad_payloads = 0
        self.share_missions(forget_on_end=False)
        # (mission, topic, payload or event) of missions whose claim settles
        self.settling: Held[tuple[str, str, object]] = self.hold(lambda m: self.receive(*m))

    def tick(self, now: float) -> None:
        self.answer_and_finish(now)
        self.tell_progress(now)

    def tell_progress(self, now: float) -> None:
        """The missions this instance is behind on: its word that it works on them (its loop
        turns; a checker stalled or stuck says nothing, and the gate gives up on it)."""
        backlog = self.inbox.queue.qsize()
        if not backlog:
            return
        for mid, watch in self.watches.items():
            if watch.progress_due(now, backlog):
                self.bus.put(self.bus.keys.gate(mid, "progress"),
                             CheckProgress(mission_id=mid, service=self.me, checked=watch.checked,
                                           backlog=backlog))

    def close(self) -> None:
        for queries in self.held.values():
            for q in queries:
                q.drop()
        for pub in self.publishers.values():
            pub.close()

    def on_event(self, mid: str, e: MissionEvent) -> None:
        """Claims and ends are followed whoever's the mission is; a kinematics' claim of a
        later attempt means the mission is flown again."""
        retry = e.kind == "claimed" and e.service.startswith("kinematics/") and (e.attempt or 1) > 1
        if retry and mid in self.watches and self.share.assigner.holds(mid):
            self.check_afresh(mid)
        self.settling.add(mid, (mid, "events", e))

    def check_afresh(self, mid: str) -> None:
        """The mission is flown again from its start: its states so far are not this flight's."""
        old = self.watches.pop(mid)
        if old.plan is None:
            return
        self.log("flown again: checking afresh", mid)
        watch = self.watches[mid] = MissionWatch(mid, time.monotonic())
        early, results = watch.on_plan(old.plan, time.monotonic())
        if early is not None:
            self.put(mid, "verdict", early)

    def receive(self, mid: str, topic: str, message) -> None:
        """A message of a mission of this instance's: its plan, a block of its states (the
        gate's key: the only states here) or an event."""
        now = time.monotonic()
        if topic == "plan":
            self.on_plan(mid, message, now)
        elif mid in self.finished:
            return  # late messages of a mission whose verdict is out
        elif topic == "state":
            block = self.configurations(mid, message)
            if block:
                watch = self.watch(mid, now)
                self.clear(mid, watch.on_states(block, now))
                self.publish_coverage(mid, watch)
                if watch.plan is None and self.ask_start(mid):
                    # States of a mission whose plan we never saw (this service restarted
                    # mid-mission): its plan is asked for, and checked from then on.
                    self.log("states came before the plan: asking the planner for it", mid)
        elif topic == "events":
            if message.kind in TERMINAL and mid in self.watches:
                self.watches[mid].on_end(now)

    def on_plan(self, mid: str, payload: bytes, now: float) -> None:
        try:
            plan = decode(Plan, payload)
        except DecodeError:
            return  # the planner's own message: a bad one is its bug, reported there
        if plan.mission_id != mid:
            return  # likewise
        old = self.watches.get(mid)
        if old is not None and old.plan is not None and old.plan == plan:
            return  # the planner's answer to a late joiner: the plan we have
        if mid in self.finished:
            self.finished.remove(mid)  # the same id submitted again
        old = self.watches.pop(mid, None)
        if old is not None and old.plan is not None:
            self.finish(mid, old)
        watch = MissionWatch(mid, now)
        if old is not None and old.plan is None:
            watch.pending = old.pending  # states that came before this plan
        self.watches[mid] = watch
        early, results = watch.on_plan(plan, now)
        if early is not None:
            self.log(f"unchecked: {early.detail}", mid)
            self.put(mid, "verdict", early)
        self.clear(mid, results)
        self.publish_coverage(mid, watch)

    def on_query(self, query: zenoh.Query) -> None:
        parsed = self.bus.keys.parse_mission(str(query.key_expr))
        try:
            ask = decode(VerdictQuery, query.payload.to_bytes() if query.payload else b"")
        except DecodeError:
            query.drop()
            return
        if parsed is None or parsed[0] != ask.mission_id:
            query.drop()
            return
        mid = ask.mission_id
        if not (self.share.assigner.holds(mid) or self.share.assigner.owner(mid) == self.instance):
            query.drop()  # another instance's mission: that one answers
            return
        now = time.monotonic()
        watch = self.watches.get(mid)
        if watch is None:  # a plan never seen, or a verdict already given: say what we know
            watch = self.watches[mid] = MissionWatch(mid, now)
        watch.on_query(ask.states, now)
        self.held.setdefault(mid, []).append(query)

    def watch(self, mid: str, now: float) -> MissionWatch:
        if mid not in self.watches:
            self.watches[mid] = MissionWatch(mid, now)
        return self.watches[mid]

    def configurations(self, mid: str, payload: bytes) -> list[Configuration]:
        """A block's states as the check needs them: read at once when every line is a valid
        state of the mission (checker.configurations_of), else decoded line by line (a bad line
        counted, logged and left out)."""
        block = configurations_of(payload, mid)
        if block is None:
            block = [configuration_of(s) for line in lines(payload)
                     if (s := self.decoded(RobotState, mid, line)) is not None]
        return block

    def clear(self, mid: str, clearances: list[ClearanceLine]) -> None:
        """A block's Clearances to the kinematics, in one message (nothing: not checked yet)."""
        if clearances:
            self.publisher(mid)(b"\n".join(c.line for c in clearances))

    def publish_coverage(self, mid: str, watch: MissionWatch, final: bool = False) -> None:
        """The looks per region sample that fell due with the states checked (docs/keyspace.md,
        Coverage), and the final ones at the end."""
        for update in watch.checker.take_coverage(final) if watch.checker is not None else ():
            self.put(mid, "coverage", update)

    def publisher(self, mid: str) -> Publisher:
        pub = self.publishers.get(mid)
        if pub is None:
            pub = self.publishers[mid] = self.bus.publisher(self.bus.keys.gate(mid, "clearance"),
                                                            express=True)
        return pub

    def decoded(self, model, mid: str, payload: bytes):
        try:
            return decode(model, payload)
        except DecodeError as err:
            self.bad_payloads += 1
            if self.bad_payloads <= 10 or self.bad_payloads % 1000 == 0:
                self.log(f"{self.bus.keys.gate(mid, 'state')}: ignored ({self.bad_payloads} so "
                         f"far): {err}")
            return None

    def answer_and_finish(self, now: float) -> None:
        for mid in [m for m, w in self.watches.items() if w.answerable(now) or w.done(now)]:
            self.finish(mid, self.watches.pop(mid))

    def finish(self, mid: str, watch: MissionWatch) -> None:
        verdict = watch.verdict()
        if watch.plan is not None:  # on the topic first: everyone has it before the summary
            self.publish_coverage(mid, watch, final=True)
            self.put(mid, "verdict", verdict)
            self.log(f"{verdict.verdict} over {verdict.states_checked} states"
                + (f", min clearance {verdict.min_distance * 1e3:.1f} mm ({' / '.join(verdict.min_pair)})"
                   if verdict.min_distance is not None and verdict.min_pair else "")
                + (f" ({verdict.detail})" if verdict.detail else ""), mid)
        self.reply_verdict(mid, verdict)
        pub = self.publishers.pop(mid, None)
        if pub is not None:
            pub.close()
        self.finished.append(mid)

    def reply_verdict(self, mid: str, verdict: CollisionSummary) -> None:
        payload = encode(verdict)
        for query in self.held.pop(mid, []):
            try:
                query.reply(str(query.key_expr), payload)
            finally:
                query.drop()
