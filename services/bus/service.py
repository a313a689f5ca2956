"""What every service is, in one place: its name and instance, its bus and stop flag, one inbox
for all it listens to, a handler per topic, its share of the missions, what it holds while a
claim settles, the questions of a late joiner, and its log.

A service says in its `__init__` what it listens to (`listen`, `answer`), whether missions
are shared among its instances (`share_missions`) and what it holds while a claim settles
(`hold`). The default `run` then reads the inbox and dispatches each item:
- a published message, by its key's space and topic, to `handler(mission_id, payload)`; an
  event is first noted by the share (claims, ends), and its handler gets it decoded
  (`handler(mission_id, MissionEvent)`); a late joiner's answers (`ask_start`) come the same
  way as what is published;
- a query, by its topic, to `handler(query)` (the handler replies and drops it, now or later);
- a liveliness change to `on_liveliness` (by default: the share's membership), and an instance's
  withdrawal from the share (or return) to the share;
- a transport of the session opened or closed to `on_link` (a service that asked for them:
  `bus.watch_links(self.inbox)`);
then settles every Held and calls `tick(now)`. An exception while handling one item is logged
with the item's key, and the loop goes on: one mission's bug must not stop the others.

Services that drain a Zenoh channel themselves for speed (recorder, viewer, foxglove) keep
their own loop and use the rest (`ask_start`, `log`, `publish_event`).
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from typing import Any

import zenoh
from pydantic import BaseModel

from services.messages import DecodeError, MissionEvent, decode, instance_name, mission_event

from .logs import configure_logging
from .session import Bus, Inbox, Link, Liveliness, Received, Withdrawal
from .share import Held, Share, StartRequests

Handler = Callable[[str, Any], None]

configure_logging()


class Service:
    name = "service"
    # Added to the process's nice value: an observer that may fall behind for a moment and
    # catch up (the recorder) yields the CPU to the services a mission's outcome waits for.
    niceness = 0
    # s the default loop waits for an item: while a claim settles, and otherwise.
    busy_wait = 0.02
    idle_wait = 0.1

    def __init__(self, bus: Bus, stop: threading.Event, instance: str | None = None) -> None:
        self.bus = bus
        self.stop = stop
        self.instance = instance or instance_name()
        self.me = f"{self.name}/{self.instance}"
        self.inbox = Inbox()
        self.share: Share | None = None
        self._logger = logging.getLogger(f"flyalong.{self.name}")
        self._handlers: dict[tuple[str, str], Handler] = {}
        self._queries: dict[str, Callable[[zenoh.Query], None]] = {}
        self._held: list[Held] = []
        self._start: StartRequests | None = None

    # ---- what it listens to

    def listen(self, topic: str, handler: Handler, space: str = "missions") -> None:
        """Every mission's `topic` in `space` ("missions", "gate" or "replays") to `handler`."""
        keys = self.bus.keys
        key = {"missions": keys.all_missions, "gate": keys.all_gates,
               "replays": keys.all_replays}[space](topic)
        self._handlers[(space, topic)] = handler
        self.bus.subscribe(key, self.inbox)

    def answer(self, topic: str, handler: Callable[[zenoh.Query], None]) -> None:
        """Queries on every mission's `topic` to `handler`, which replies and drops each."""
        self._queries[topic] = handler
        self.bus.queryable(self.bus.keys.all_missions(topic), self.inbox)

    def share_missions(self, forget_on_end: bool = True) -> Share:
        """Missions shared among this service's instances (services.bus.share)."""
        self.share = Share(self, self.inbox, forget_on_end=forget_on_end)
        return self.share

    def hold(self, handle: Callable, latest_only: bool = False) -> Held:
        """What is held per mission while its claim settles, handed to `handle` once it is
        this instance's; settled at every turn of the loop."""
        assert self.share is not None, "share_missions() first"
        held: Held = Held(self.share, handle, latest_only=latest_only)
        self._held.append(held)
        return held

    def ask_start(self, mission_id: str) -> bool:
        """Ask the planner, once a mission, for the spec and plan of a mission whose start this
        service missed; the answers come into the inbox as published messages do. True if
        asked now."""
        if self._start is None:
            self._start = StartRequests(self.bus, self.inbox)
        return self._start.ask(mission_id)

    # ---- the loop

    def run(self) -> None:
        try:
            while not self.stop.is_set():
                item = self.inbox.get(timeout=self.busy_wait if self.busy() else self.idle_wait)
                try:
                    if item is not None:
                        self.dispatch(item)
                    for held in self._held:
                        held.settle()
                    self.tick(time.monotonic())
                except Exception as err:  # noqa: BLE001 - one mission's bug must not stop the rest
                    self.log(f"{getattr(item, 'key', None) or getattr(item, 'key_expr', 'tick')}: "
                             f"{err!r}")
        finally:
            self.close()

    def busy(self) -> bool:
        """Whether something waits on time (a claim settling): the loop then looks more often."""
        return any(self._held)

    def dispatch(self, item: object) -> None:
        if isinstance(item, Received):
            self.on_message(item.key, item.payload)
        elif isinstance(item, Liveliness):
            self.on_liveliness(item)
        elif isinstance(item, Link):
            self.on_link(item)
        elif isinstance(item, Withdrawal) and self.share is not None:
            self.share.on_liveliness(item)  # the share's own: who takes no new missions
        elif isinstance(item, zenoh.Query):
            parsed = self.bus.keys.parse_mission(str(item.key_expr))
            handler = self._queries.get(parsed[1]) if parsed is not None else None
            if handler is None:
                item.drop()
            else:
                handler(item)

    def on_message(self, key: str, payload: bytes) -> None:
        """A published message (or a late joiner's answer) to its topic's handler."""
        parsed = self._parse(key)
        if parsed is None:
            return
        space, mission_id, topic = parsed
        handler = self._handlers.get((space, topic))
        if topic == "events" and space == "missions":
            event = self._event(payload)
            if event is not None and handler is not None:
                handler(mission_id, event)
        elif handler is not None:
            handler(mission_id, payload)

    def _parse(self, key: str) -> tuple[str, str, str] | None:
        """(space, mission, topic) of a key of this service's prefix."""
        keys = self.bus.keys
        for space, parse in (("missions", keys.parse_mission), ("gate", keys.parse_gate),
                             ("replays", keys.parse_replay)):
            parsed = parse(key)
            if parsed is not None:
                return space, *parsed
        return None

    def _event(self, payload: bytes) -> MissionEvent | None:
        if self.share is not None:
            return self.share.event(payload)
        try:
            return decode(MissionEvent, payload)
        except DecodeError:
            return None

    def on_liveliness(self, item: Liveliness) -> None:
        if self.share is not None:
            self.share.on_liveliness(item)

    def on_link(self, item: Link) -> None:
        """A transport of this session opened or closed (only with `bus.watch_links(inbox)`)."""

    def tick(self, now: float) -> None:
        """Once a turn of the loop, after the item: what is due by time."""

    def close(self) -> None:
        """When the loop ends (the stop flag, or the process stopping)."""

    # ---- what it says

    def log(self, text: str, mission_id: str | None = None) -> None:
        """One line of this service's log: `[service/instance] mission: text`."""
        self._logger.info(text, extra={"instance": self.instance, "mission": mission_id})

    def publish_event(self, mission_id: str, kind: str, **kw) -> None:
        """A MissionEvent of this service (keywords as services.messages.mission_event's)."""
        try:
            self.bus.put(self.bus.keys.mission(mission_id, "events"),
                         mission_event(mission_id, kind, self.me, **kw))
        except ValueError as err:  # a mission id that is no key chunk: nobody can listen to it
            self.log(f"cannot report {kind} for {mission_id!r}: {err}")

    def put(self, mission_id: str, topic: str, message: BaseModel) -> None:
        self.bus.put(self.bus.keys.mission(mission_id, topic), message)
