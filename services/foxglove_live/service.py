"""`flyalong service foxglove`: the live Foxglove view. Foxglove's WebSocket server (from its
SDK) on FLYALONG_FOXGLOVE_HOST:FLYALONG_FOXGLOVE_PORT (127.0.0.1:8765), fed every mission on
the bus: Foxglove or Lichtblick, connected to `ws://127.0.0.1:8765`, shows the robot moving as
it flies, with the channels of a recording (docs/recording.md)."""

from __future__ import annotations

import json
import threading
import time

import foxglove

from services.bus import Bus
from services.bus.service import Service
from services.messages import TOPIC_MODELS, flat_json_schema, parse_mission_key
from services.recorder.schemas import FOXGLOVE_CHANNELS, FOXGLOVE_ENCODING, foxglove_schema

from .config import load_foxglove_config
from .live import LATCHED, LiveMissions, Out

INBOX = 20_000  # messages waiting in Zenoh's FIFO channel; beyond, publishers are held back


class _Resubscribed:
    """The server's listener: which latched channels a client has just subscribed to (the
    service sends them the last message again; the SDK calls this on its own thread)."""

    def __init__(self) -> None:
        self.topics: set[str] = set()
        self.lock = threading.Lock()

    def on_subscribe(self, client, channel) -> None:
        if channel.topic in LATCHED:
            with self.lock:
                self.topics.add(channel.topic)

    def take(self) -> set[str]:
        with self.lock:
            topics, self.topics = self.topics, set()
        return topics


class FoxgloveLiveService(Service):
    name = "foxglove"

    def __init__(self, bus: Bus, stop: threading.Event, instance: str | None = None) -> None:
        super().__init__(bus, stop, instance)
        self.config = load_foxglove_config()
        self.context = foxglove.Context()
        self.listener = _Resubscribed()
        self.server = foxglove.start_server(name="flyalong", host=self.config.host,
                                            port=self.config.port, context=self.context,
                                            server_listener=self.listener)
        self.channels: dict[str, foxglove.Channel] = {}
        for topic, message in FOXGLOVE_CHANNELS.items():
            name, encoding, data = foxglove_schema(message)
            self.channels[topic] = foxglove.Channel(
                topic, schema=foxglove.Schema(name=name, encoding=encoding, data=data),
                message_encoding=FOXGLOVE_ENCODING, context=self.context)
        self.schemas = {topic: foxglove.Schema(name=model.__name__, encoding="jsonschema",
                                               data=json.dumps(flat_json_schema(model)).encode())
                        for topic, model in TOPIC_MODELS.items()}
        self.live = LiveMissions(bus.keys.prefix)
        self.subscriber = bus.channel(bus.keys.all_missions("**"), INBOX)
        self.log(f"foxglove: ws://{self.config.host}:{self.server.port}")

    def run(self) -> None:
        try:
            while not self.stop.is_set():
                sample = self.subscriber.try_recv()
                if sample is None:
                    while (reply := self.inbox.get(timeout=0)) is not None:  # ask_start's
                        self.receive(reply.key, reply.payload)
                    for topic in self.listener.take() & set(self.live.latched):
                        self.send(self.live.latched[topic])
                    time.sleep(0.005)
                    continue
                self.receive(str(sample.key_expr), sample.payload.to_bytes())
                self.ask_for_the_start(str(sample.key_expr))
        finally:
            self.subscriber.undeclare()
            self.server.stop()

    def receive(self, key: str, payload: bytes) -> None:
        try:
            for out in self.live.receive(key, payload, time.time_ns()):
                self.send(out)
            self.forget()
        except Exception as err:  # noqa: BLE001 - one bad message must not stop the view
            self.log(f"{key}: not sent: {err!r}")

    def ask_for_the_start(self, key: str) -> None:
        """A mission seen without its spec (it was published before this service's subscription
        reached its publisher, or before it started): ask the planner for the spec and the plan,
        which give the robot, its meshes and the planned path."""
        parsed = self.bus.keys.parse_mission(key)
        if parsed is None or parsed[1] == "spec":
            return
        mission = self.live.missions.get(parsed[0])
        if mission is None or mission.foxglove.frames_tried:
            return
        self.ask_start(parsed[0])

    def send(self, out: Out) -> None:
        channel = self.channels.get(out.topic)
        if channel is None and out.mission_key:
            parsed = parse_mission_key(out.topic)
            assert parsed is not None
            channel = self.channels[out.topic] = foxglove.Channel(
                out.topic, schema=self.schemas[parsed[1]], message_encoding="json",
                context=self.context)
        if channel is not None:
            channel.log(out.data, log_time=out.log_ns)

    def forget(self) -> None:
        """Close the channels of missions no longer followed (their topics go from the list)."""
        for mission_id in self.live.forgotten:
            for topic in TOPIC_MODELS:
                channel = self.channels.pop(self.bus.keys.mission(mission_id, topic), None)
                if channel is not None:
                    channel.close()
        self.live.forgotten.clear()
