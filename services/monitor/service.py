"""The monitor service: notices a service that dies while it holds a mission and ends that
mission `failed` (reason service-lost) so that nothing waits for it forever."""

from __future__ import annotations

import threading
import time

from services.bus import Bus, Liveliness
from services.bus.service import Service
from services.messages import MissionEvent

from .book import MissionBook, Verdict


class MonitorService(Service):
    name = "monitor"

    def __init__(self, bus: Bus, stop: threading.Event, instance: str | None = None) -> None:
        super().__init__(bus, stop, instance)
        self.book = MissionBook()
        self.listen("events", self.on_event)
        bus.watch_services(self.inbox)  # every service's, not only the monitor's own

    def on_event(self, mission_id: str, event: MissionEvent) -> None:
        self.book.on_event(event, time.monotonic())

    def on_liveliness(self, item: Liveliness) -> None:
        self.end(self.book.on_liveliness(item.service, item.instance, item.alive, time.monotonic()))

    def tick(self, now: float) -> None:
        self.end(self.book.on_tick(now))

    def end(self, verdicts: list[Verdict]) -> None:
        for v in verdicts:
            self.publish_event(v.mission_id, "failed", reason=v.reason, detail=v.detail,
                               sim_time=v.sim_time, verdict="unchecked")
