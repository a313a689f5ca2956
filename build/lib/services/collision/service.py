"""The collision service: MissionSpec (…/spec) and RobotStates (…/state) in; a Clearance per
state (…/clearance), a `failed` event (reason collision) at first contact, and the
CollisionSummary (…/verdict) when the stream has ended (…/summary or a terminal event).

One thread does the work; the Zenoh callbacks only queue (services.bus.Inbox). A state is
~0.1 ms of work here (bench/collision.py): one core keeps up with a 1 kHz stream.
"""

from __future__ import annotations

import threading
import time
from collections import OrderedDict, deque

from services.bus import Bus, DecodeError, Received, decode
from services.bus.runner import Service, log
from services.bus.session import Publisher
from services.messages import MissionEvent, MissionSpec, MissionSummary, RobotState

from .stream import Checked, MissionWatch

FINISHED_MEMORY = 1024  # ids whose verdict is out: their late messages are ignored


class CollisionService(Service):
    name = "collision"

    def __init__(self, bus: Bus, stop: threading.Event, instance: str | None = None) -> None:
        super().__init__(bus, stop, instance)
        self.inbox = bus.subscribe(bus.keys.all_missions("spec"))
        for topic in ("state", "events", "summary"):
            bus.subscribe(bus.keys.all_missions(topic), self.inbox)
        self.watches: OrderedDict[str, MissionWatch] = OrderedDict()
        self.publishers: dict[str, Publisher] = {}
        self.finished: deque[str] = deque(maxlen=FINISHED_MEMORY)
        self.bad_payloads = 0

    def run(self) -> None:
        try:
            while not self.stop.is_set():
                item = self.inbox.get(timeout=0.1)
                try:
                    if isinstance(item, Received):
                        self.receive(item)
                    self.finish_ended(time.monotonic())
                except Exception as err:  # one mission's bug must not stop the others
                    log(self.name, f"{getattr(item, 'key', 'finishing')}: {err!r}")
        finally:
            for pub in self.publishers.values():
                pub.close()

    def receive(self, item: Received) -> None:
        parsed = self.bus.keys.parse_mission(item.key)
        if parsed is None:
            return
        mid, topic = parsed
        now = time.monotonic()
        if topic == "spec":
            self.on_spec(mid, item.payload, now)
        elif mid in self.finished:
            return  # late messages of a mission whose verdict is out
        elif topic == "state":
            state = self.decoded(RobotState, item)
            if state is not None:
                self.publish(mid, self.watch(mid, now).on_state(state, now))
        elif topic == "summary":
            summary = self.decoded(MissionSummary, item)
            if summary is not None and mid in self.watches:
                self.watches[mid].on_end(now, summary.states)
        elif topic == "events":
            e = self.decoded(MissionEvent, item)
            if (e is not None and e.kind in ("completed", "failed") and mid in self.watches
                    and not e.service.startswith(f"{self.name}/")):
                self.watches[mid].on_end(now)

    def on_spec(self, mid: str, payload: bytes, now: float) -> None:
        try:
            spec = decode(MissionSpec, payload)
        except DecodeError:
            return  # the planner reports a bad spec
        if spec.id != mid:
            return  # likewise
        if mid in self.finished:
            self.finished.remove(mid)  # the same id submitted again
        old = self.watches.pop(mid, None)
        if old is not None and old.spec is not None:
            self.finish(mid, old)
        watch = MissionWatch(mid, now)
        if old is not None and old.spec is None:
            watch.pending = old.pending  # states that came before this spec
        self.watches[mid] = watch
        error, results = watch.on_spec(spec, now)
        if error is not None:
            log(self.name, f"{mid}: {error}")
            self.publish_event(mid, "failed", reason="invalid", detail=error)
        for r in results:
            self.publish(mid, r)

    def watch(self, mid: str, now: float) -> MissionWatch:
        if mid not in self.watches:
            self.watches[mid] = MissionWatch(mid, now)
        return self.watches[mid]

    def decoded(self, model, item: Received):
        try:
            return decode(model, item.payload)
        except DecodeError as err:
            self.bad_payloads += 1
            if self.bad_payloads <= 10 or self.bad_payloads % 1000 == 0:
                log(self.name, f"{item.key}: ignored ({self.bad_payloads} so far): {err}")
            return None

    def publish(self, mid: str, checked: Checked | None) -> None:
        if checked is None:
            return
        pub = self.publishers.get(mid)
        if pub is None:
            pub = self.publishers[mid] = self.bus.publisher(self.bus.keys.mission(mid, "clearance"))
        pub(checked.clearance)
        if checked.contact_detail is not None:
            self.publish_event(mid, "failed", reason="collision", sim_time=checked.contact_time,
                               detail=checked.contact_detail)

    def finish_ended(self, now: float) -> None:
        for mid in [m for m, w in self.watches.items() if w.done(now)]:
            self.finish(mid, self.watches.pop(mid))

    def finish(self, mid: str, watch: MissionWatch) -> None:
        verdict = watch.verdict()
        if verdict is not None:
            self.put(mid, "verdict", verdict)
            log(self.name, f"{mid}: {verdict.verdict}, min clearance {verdict.min_distance * 1e3:.1f} mm "
                f"({' / '.join(verdict.min_pair)}) over {verdict.states_checked} states")
        pub = self.publishers.pop(mid, None)
        if pub is not None:
            pub.close()
        self.finished.append(mid)
