"""One place that opens a Zenoh session for Flyalong, and the few things done with it.

Zenoh forbids calling its API from inside a callback, and a callback that blocks stalls the
session: every subscription here only puts what arrives into a queue (`Inbox`), read by the
caller's own threads.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import zenoh
from pydantic import BaseModel

from services.messages import ENCODING, Keys, encode, instance_name

from .config import BusConfig, load_config

log = logging.getLogger("flyalong.bus")


@dataclass
class Received:
    key: str
    payload: bytes


@dataclass
class Liveliness:
    service: str
    instance: str
    alive: bool


@dataclass
class Link:
    """A transport of this session to another Zenoh node (the router, a peer) opened (`up`)
    or closed."""

    zid: str
    up: bool


class Reach:
    """Whether this session reaches the bus, from its Links: it is cut off once the last of
    its transports has closed (a client's router gone, its lease expired), and back once one
    opens again. Zenoh reconnects by itself; what was published meanwhile never reached it,
    nor what it published: the router dropped its liveliness tokens when the link closed."""

    def __init__(self) -> None:
        self.open: set[str] = set()
        self.cut_since: float | None = None  # monotonic time it was cut off (None: it reaches)

    def on(self, link: Link, now: float) -> str | None:
        """"cut" when this Link leaves the session with no transport, "back" when it ends a
        cut, None otherwise."""
        if link.up:
            self.open.add(link.zid)
            if self.cut_since is not None:
                self.cut_since = None
                return "back"
            return None
        had = bool(self.open)
        self.open.discard(link.zid)
        if had and not self.open:
            self.cut_since = now
            return "cut"
        return None


@dataclass
class Withdrawal:
    """An instance out of its service's share of the missions (`out`), or back in."""

    service: str
    instance: str
    out: bool


class Inbox:
    """What a subscription delivers, waiting to be read; bounded so a slow reader cannot make
    memory grow without end (the oldest messages go first, counted in `dropped`)."""

    def __init__(self, maxsize: int = 100_000) -> None:
        self.queue: queue.Queue = queue.Queue(maxsize=maxsize)
        self.dropped = 0

    def put(self, item: object) -> None:
        try:
            self.queue.put_nowait(item)
        except queue.Full:
            try:
                self.queue.get_nowait()
                self.dropped += 1
            except queue.Empty:
                pass
            self.queue.put_nowait(item)

    def empty(self) -> bool:
        """Nothing waits to be read (at this moment)."""
        return self.queue.empty()

    def get(self, timeout: float | None = None):
        """The next item, or None after `timeout` seconds."""
        try:
            return self.queue.get(timeout=timeout)
        except queue.Empty:
            return None


class BusUnreachable(RuntimeError):
    pass


class Publisher:
    def __init__(self, pub: zenoh.Publisher) -> None:
        self._pub = pub

    def __call__(self, message: BaseModel | bytes) -> None:
        self._pub.put(message if isinstance(message, bytes) else encode(message))

    def close(self) -> None:
        self._pub.undeclare()


class Bus:
    """A Zenoh session with Flyalong's key space. Use as a context manager: an unclosed
    session with callback subscribers keeps a process from exiting."""

    def __init__(self, config: BusConfig | None = None, open_timeout: float = 30.0) -> None:
        self.config = config or load_config()
        self.keys = Keys(self.config.prefix)
        self.session = self._open(open_timeout)
        self.opened = time.monotonic()  # when the session joined (it learns of the others after)
        self._closed = False
        self._lock = threading.Lock()
        self._handles: list = []

    def _open(self, timeout: float) -> zenoh.Session:
        """A client whose router is not up yet fails to open: wait for it (containers and
        hosts start in any order), then say clearly what could not be reached."""
        deadline = time.monotonic() + timeout
        while True:
            try:
                return zenoh.open(self.config.zenoh())
            except zenoh.ZError as err:
                if time.monotonic() >= deadline:
                    raise BusUnreachable(
                        f"cannot open a Zenoh {self.config.mode} session to "
                        f"{', '.join(self.config.connect) or '(no endpoint)'}: {err}") from None
                time.sleep(0.5)

    def __enter__(self) -> Bus:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        with self._lock:
            if self._closed:
                return
            self._closed = True
        self.session.close()

    def publisher(self, key: str, express: bool = False) -> Publisher:
        """A declared publisher for a stream (cheaper per message than `put`); close it.
        `express`: sent at once, not batched (Zenoh batches for up to 1 ms by default): for
        the stream whose round trip paces a mission (states and their Clearances)."""
        return Publisher(self.session.declare_publisher(
            key, encoding=zenoh.Encoding(ENCODING),
            congestion_control=zenoh.CongestionControl.BLOCK, express=express))

    def put(self, key: str, message: BaseModel | bytes) -> None:
        payload = message if isinstance(message, bytes) else encode(message)
        self.session.put(key, payload, encoding=zenoh.Encoding(ENCODING),
                         congestion_control=zenoh.CongestionControl.BLOCK)

    def subscribe(self, key: str, inbox: Inbox | None = None) -> Inbox:
        """Everything published on `key` (a key expression) goes into the returned inbox as
        Received(key, payload)."""
        box = inbox or Inbox()
        sub = self.session.declare_subscriber(
            key, lambda s: box.put(Received(str(s.key_expr), s.payload.to_bytes())))
        self._handles.append(sub)
        return box

    def channel(self, key: str, capacity: int, lossy: bool = False):  # -> zenoh.Subscriber
        """A subscriber whose samples wait in Zenoh's own channel (Rust side) until the reader
        takes them (`try_recv()`; `undeclare()` when done): no Python runs on Zenoh's thread per
        message. FIFO by default, so a slow reader holds its publishers back (they publish with
        congestion control BLOCK) rather than lose anything; `lossy`: a ring that keeps the
        newest `capacity` (a viewer, which only draws the present)."""
        handler = zenoh.handlers.RingChannel(capacity) if lossy else zenoh.handlers.FifoChannel(capacity)
        sub = self.session.declare_subscriber(key, handler)
        self._handles.append(sub)
        return sub

    def on_sample(self, key: str, callback: Callable[[str, bytes], None]):  # -> zenoh.Subscriber
        """`callback(key, payload)` on Zenoh's thread for every sample on `key`: it must only
        hand the payload over (Zenoh forbids calling its API there)."""
        sub = self.session.declare_subscriber(
            key, lambda s: callback(str(s.key_expr), s.payload.to_bytes()))
        self._handles.append(sub)
        return sub

    def queryable(self, key: str, inbox: Inbox) -> None:
        """Queries on `key` go into `inbox` as zenoh.Query objects: the reader answers each
        (`query.reply(...)`, then `query.drop()`), later and from its own thread if it likes."""
        self._handles.append(self.session.declare_queryable(key, inbox.put))

    def serve(self, key: str, answer: Callable[[str], bytes | None]) -> None:
        """Answer queries on `key` with `answer(the query's key)` (None: no reply), on a thread
        of its own: an answer may take a while (a model's files read and packed) and Zenoh's
        thread must not wait for it."""
        box = Inbox(maxsize=256)
        self.queryable(key, box)

        def loop() -> None:
            while not self._closed:
                query = box.get(timeout=0.5)
                if query is None:
                    continue
                try:
                    payload = answer(str(query.key_expr))
                    if payload is not None:
                        query.reply(str(query.key_expr), payload)
                except Exception:  # noqa: BLE001 - one bad answer must not end the others
                    log.exception("answering %s", query.key_expr)
                finally:
                    query.drop()

        threading.Thread(target=loop, name=f"serve {key}", daemon=True).start()

    def fetch(self, key: str, timeout: float) -> bytes | None:
        """The first reply to a query on `key` within `timeout` seconds, None if none came."""
        for reply in self.session.get(key, timeout=timeout):
            if reply.ok is not None:
                return reply.ok.payload.to_bytes()
        return None

    def request(self, key: str, inbox: Inbox, timeout: float = 5.0,
                message: BaseModel | None = None) -> None:
        """Ask `key`'s queryables (with `message` as the payload) without waiting: each reply
        comes into `inbox` later, as Received(its key, its payload), like a published message."""

        def on_reply(reply: zenoh.Reply) -> None:
            if reply.ok is not None:
                inbox.put(Received(str(reply.ok.key_expr), reply.ok.payload.to_bytes()))

        if message is None:
            self.session.get(key, on_reply, timeout=timeout)
        else:
            self.session.get(key, on_reply, payload=encode(message),
                             encoding=zenoh.Encoding(ENCODING), timeout=timeout)

    def ask(self, key: str, message: BaseModel, timeout: float) -> list[bytes]:
        """Query `key` with `message` as the payload; the payloads of the replies that came
        within `timeout` seconds (none at once when no queryable matches)."""
        replies = self.session.get(key, payload=encode(message), encoding=zenoh.Encoding(ENCODING),
                                   timeout=timeout)
        return [r.ok.payload.to_bytes() for r in replies if r.ok is not None]

    def token(self, service: str, instance: str | None = None) -> str:
        """Declare this process's liveliness token; returns its key."""
        key = self.keys.service(service, instance or instance_name())
        self._handles.append(self.session.liveliness().declare_token(key))
        return key

    def watch_services(self, inbox: Inbox | None = None, service: str = "*") -> Inbox:
        """Liveliness of services (those alive now, then every change) as Liveliness items."""
        box = inbox or Inbox()

        def on_sample(s: zenoh.Sample) -> None:
            parsed = self.keys.parse_service(str(s.key_expr))
            if parsed is not None:
                box.put(Liveliness(parsed[0], parsed[1], s.kind == zenoh.SampleKind.PUT))

        sub = self.session.liveliness().declare_subscriber(self.keys.all_services(service),
                                                           on_sample, history=True)
        self._handles.append(sub)
        return box

    def watch_links(self, inbox: Inbox) -> Inbox:
        """This session's transports (those open now, then every change) as Link items."""

        def on_event(e: zenoh.TransportEvent) -> None:
            inbox.put(Link(str(e.transport.zid), e.kind == zenoh.SampleKind.PUT))

        self._handles.append(self.session.info.declare_transport_events_listener(
            on_event, history=True))
        return inbox

    def withdraw(self, service: str, instance: str) -> Callable[[], None]:
        """Declare that the instance is out of its service's share (Keys.withdrawn): a token
        for as long as it is out; returns what undeclares it (back in)."""
        token = self.session.liveliness().declare_token(self.keys.withdrawn(service, instance))
        self._handles.append(token)

        def back() -> None:
            if token in self._handles:
                self._handles.remove(token)
                token.undeclare()
        return back

    def watch_withdrawals(self, inbox: Inbox, service: str = "*") -> Inbox:
        """The instances out of a service's share (those out now, then every change), as
        Withdrawal items."""
        def on_sample(s: zenoh.Sample) -> None:
            parsed = self.keys.parse_service(str(s.key_expr), space="withdrawn")
            if parsed is not None:
                inbox.put(Withdrawal(parsed[0], parsed[1], s.kind == zenoh.SampleKind.PUT))

        self._handles.append(self.session.liveliness().declare_subscriber(
            self.keys.all_withdrawn(service), on_sample, history=True))
        return inbox

    def alive(self, service: str = "*", timeout: float = 2.0) -> list[tuple[str, str]]:
        """The (service, instance) pairs alive now, by a liveliness query."""
        return self._tokens(self.keys.all_services(service), "services", timeout)

    def withdrawn(self, service: str = "*", timeout: float = 2.0) -> list[tuple[str, str]]:
        """The (service, instance) pairs out of their service's share now (Bus.withdraw)."""
        return self._tokens(self.keys.all_withdrawn(service), "withdrawn", timeout)

    def _tokens(self, key: str, space: str, timeout: float) -> list[tuple[str, str]]:
        out = []
        for reply in self.session.liveliness().get(key, timeout=timeout):
            if reply.ok is not None:
                parsed = self.keys.parse_service(str(reply.ok.key_expr), space=space)
                if parsed:
                    out.append(parsed)
        return out
