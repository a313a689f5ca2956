"""The viewer service: every mission topic from the bus into the model; the viser app draws it.

The mission messages wait in Zenoh's own ring channel (Rust side: no Python callback runs per
message, and a viewer that falls behind loses the oldest, never holds a mission back); this
thread drains it and decodes into the model; the app's render thread draws at its own capped
rate.
"""

from __future__ import annotations

import threading
import time

from services.bus import Bus
from services.bus.pace import IdlePace
from services.bus.service import Service

from .config import ViewerConfigError, load_viewer_config
from .model import ViewerModel

INBOX = 50_000  # messages waiting at most (a minute of 1 kHz states is 60 000)
# s between looks at an empty channel: while states come (the render loop draws at most 30/s),
# and once quiet (the first state after a pause shows within a frame or two)
BUSY_WAIT, IDLE_WAIT = 0.005, 0.03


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
            self.log(f"error: {err}")
            raise SystemExit(1) from None
        self.subscriber = bus.channel(bus.keys.all_missions("**"), INBOX, lossy=True)
        # A replay's spec and plan, kept off the mission keys while a planner or a kinematics is
        # on the bus (docs/recording.md, Replay): the target and the planned path to draw.
        for topic in ("spec", "plan"):
            bus.subscribe(bus.keys.all_replays(topic), self.inbox)
        self.pace = IdlePace(busy_wait=BUSY_WAIT, idle_wait=IDLE_WAIT)
        self.states = RateMeter()
        self.app.ingest_rate = self.states
        self.waiting = 0  # messages taken in the last drain: what had piled up
        self.app.backlog = lambda: self.waiting
        self.log(f"viewer at {self.app.url}")

    def run(self) -> None:
        self.app.start()
        keys = self.bus.keys
        try:
            while not self.stop.is_set():
                taken = 0
                while (sample := self.subscriber.try_recv()) is not None:
                    taken += 1
                    parsed = keys.parse_mission(str(sample.key_expr))
                    if parsed is not None:
                        mission_id, topic = parsed
                        payload = sample.payload.to_bytes()
                        if topic == "state":  # a block: its states
                            self.states.tick(time.monotonic(), payload.count(b"\n") + 1)
                        self.model.ingest(mission_id, topic, payload)
                while (item := self.inbox.get(timeout=0)) is not None:
                    aside = keys.parse_replay(item.key)
                    if aside is not None:
                        self.model.ingest(*aside, item.payload, replay=True)
                self.waiting = taken
                if taken:
                    self.pace.heard()
                else:
                    self.stop.wait(self.pace.wait())
        finally:
            self.subscriber.undeclare()
            self.app.close()
