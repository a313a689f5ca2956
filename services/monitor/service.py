"""The monitor service: notices a service that dies while it holds a mission and ends that
mission `failed` (reason service-lost) so that nothing waits for it forever."""

from __future__ import annotations

import threading
import time

from services.bus import Bus, Liveliness, Received
from services.bus.runner import Service
from services.messages import DecodeError, MissionEvent, decode

from .book import MissionBook, Verdict


class MonitorService(Service):
    name = "monitor"

    def __init__(self, bus: Bus, stop: threading.Event, instance: str | None = None) -> None:
        super().__init__(bus, stop, instance)
        self.book = MissionBook()
        self.inbox = bus.subscribe(bus.keys.all_missions("events"))
        bus.watch_services(self.inbox)

    def run(self) -> None:
        while not self.stop.is_set():
            item = self.inbox.get(timeout=0.1)
            now = time.monotonic()
            verdicts: list[Verdict] = []
            if isinstance(item, Received):
                try:
                    self.book.on_event(decode(MissionEvent, item.payload), now)
                except DecodeError:
                    pass  # not an event: nothing to follow
            elif isinstance(item, Liveliness):
                verdicts += self.book.on_liveliness(item.service, item.instance, item.alive,
                                                    now)
            verdicts += self.book.on_tick(now)
            for v in verdicts:
                self.publish_event(v.mission_id, "failed", reason=v.reason, detail=v.detail,
                                   sim_time=v.sim_time, verdict="unchecked")
