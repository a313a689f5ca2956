"""What passes from the bus thread to the HTTP side without the database: the latest state (and
clearance) of each flying mission (dashboards get them thinned) and the wake-ups of event
streams, per mission and for the dashboard's feed of every mission."""

from __future__ import annotations

import asyncio
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any


@dataclass
class LatestStates:
    """The newest RobotState payload per mission, numbered; written from Zenoh's callback
    thread (a dict store: nothing that could block or call Zenoh)."""

    latest: dict[str, tuple[int, bytes]] = field(default_factory=dict)
    total: int = 0
    _recent: deque = field(default_factory=lambda: deque(maxlen=4096))

    def offer(self, mission_id: str, payload: bytes) -> None:
        """A payload of the stream: one or more messages, one per line (the newest last)."""
        count = payload.count(b"\n") + 1
        latest = payload.rsplit(b"\n", 1)[-1] if count > 1 else payload
        n = self.latest.get(mission_id, (0, b""))[0] + count
        self.latest[mission_id] = (n, latest)
        self.total += count
        now = time.monotonic()
        self._recent.extend([now] * min(count, self._recent.maxlen or count))

    def get(self, mission_id: str) -> tuple[int, bytes] | None:
        return self.latest.get(mission_id)

    def forget(self, mission_id: str) -> None:
        self.latest.pop(mission_id, None)

    def rate(self, window: float = 5.0) -> float:
        """States per second received over the last `window` seconds."""
        now = time.monotonic()
        recent = [t for t in list(self._recent) if now - t <= window]
        if len(recent) >= self._recent.maxlen:  # type: ignore[operator]
            span = now - recent[0]
            return len(recent) / span if span > 0 else 0.0
        return len(recent) / window


class EventHub:
    """Wakes the event streams of a mission when the follower has stored a new event; called
    from any thread, the streams wait on the event loop."""

    def __init__(self) -> None:
        self.loop: asyncio.AbstractEventLoop | None = None
        self.waiting: dict[str, set[asyncio.Event]] = {}
        self.lock = threading.Lock()
        self.clients = 0
        self.feeds: set[Feed] = set()  # the dashboard's streams of every mission's changes
        self.channels: dict[str, Any] = {}  # the fan-out of each followed mission (sse.Channel)

    def bind(self, loop: asyncio.AbstractEventLoop) -> None:
        self.loop = loop

    def notify(self, mission_id: str) -> None:
        loop = self.loop
        if loop is not None and not loop.is_closed():
            loop.call_soon_threadsafe(self._wake, mission_id)

    def _wake(self, mission_id: str) -> None:
        for ev in self.waiting.get(mission_id, ()):
            ev.set()
        for feed in self.feeds:
            feed.changed.add(mission_id)
            feed.wake.set()

    def feed(self) -> Feed:
        """A listener told of every mission that changes from now on."""
        f = Feed()
        self.feeds.add(f)
        return f

    def release_feed(self, f: Feed) -> None:
        self.feeds.discard(f)

    def waiter(self, mission_id: str) -> asyncio.Event:
        ev = asyncio.Event()
        self.waiting.setdefault(mission_id, set()).add(ev)
        return ev

    def release(self, mission_id: str, ev: asyncio.Event) -> None:
        group = self.waiting.get(mission_id)
        if group is not None:
            group.discard(ev)
            if not group:
                del self.waiting[mission_id]


@dataclass(eq=False)
class Feed:
    """The ids of the missions changed since the listener last looked (a set: a slow listener
    costs one entry per mission, not one per change)."""

    changed: set[str] = field(default_factory=set)
    wake: asyncio.Event = field(default_factory=asyncio.Event)

    def take(self) -> set[str]:
        out, self.changed = self.changed, set()
        self.wake.clear()
        return out
