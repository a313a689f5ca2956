"""The viewer service: every mission topic from the bus into the model; the viser app draws it.

The Zenoh callback only enqueues (services.bus.Inbox); this thread decodes into the model;
the app's render thread draws at its own capped rate.
"""

from __future__ import annotations

import threading
import time

from services.bus import Bus, Inbox
from services.bus.runner import Service, log

from .config import ViewerConfigError, load_viewer_config
from .model import ViewerModel

INBOX = 50_000  # messages waiting at most (a minute of 1 kHz states is 60 000)


class ViewerService(Service):
    name = "viewer"

    def __init__(self, bus: Bus, stop: threading.Event, instance: str | None = None) -> None:
        super().__init__(bus, stop, instance)
        from .app import PortInUse, RateMeter, ViewerApp

        try:
            config = load_viewer_config()
            self.model = ViewerModel()
            self.app = ViewerApp(self.model, config.host, config.port)
        except (PortInUse, ViewerConfigError) as err:
            log(self.name, f"error: {err}")
            raise SystemExit(1) from None
        self.inbox = bus.subscribe(bus.keys.all_missions("**"), Inbox(INBOX))
        # A replay's spec and plan, kept off the mission keys while a planner or a kinematics is
        # on the bus (docs/recording.md, Replay): the target and the planned path to draw.
        for topic in ("spec", "plan"):
            bus.subscribe(bus.keys.all_replays(topic), self.inbox)
        self.states = RateMeter()
        self.app.ingest_rate = self.states
        self.app.backlog = self.inbox.queue.qsize
        log(self.name, f"viewer at {self.app.url}")

    def run(self) -> None:
        self.app.start()
        keys = self.bus.keys
        try:
            while not self.stop.is_set():
                item = self.inbox.get(timeout=0.2)
                while item is not None:
                    parsed = keys.parse_mission(item.key)
                    if parsed is not None:
                        mission_id, topic = parsed
                        if topic == "state":
                            self.states.tick(time.monotonic())
                        self.model.ingest(mission_id, topic, item.payload)
                    elif (aside := keys.parse_replay(item.key)) is not None:
                        self.model.ingest(*aside, item.payload, replay=True)
                    item = self.inbox.get(timeout=0)
        finally:
            self.app.close()
