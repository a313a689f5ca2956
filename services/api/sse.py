"""Server-Sent Events of a mission: every stored event (`id:` its sequence number, so a client
resuming with Last-Event-ID gets each event exactly once, across API restarts too: they come
from the database), and thinned live states (`event: state`, no id) and with each the latest
clearance (`event: clearance`) and coverage update (`event: coverage`) when asked for.

After the terminal event the stream ends, once the mission's files are closed: with a recorder
on the bus that has not closed them yet, the stream waits (at most FILES_WAIT) for the
recorder's `artifacts-ready`, so a client that downloads on it gets whole files. A client that
reconnects to a mission that has nothing more to say gets 204, which tells EventSource to stop
reconnecting.
"""

from __future__ import annotations

import asyncio
import bisect
import json
import time
from collections.abc import AsyncIterator, Callable

from starlette.concurrency import run_in_threadpool

from services.messages import MissionEvent

from .lifecycle import TERMINAL
from .live import EventHub, LatestStates
from .store import UNAVAILABLE, Store

KEEPALIVE = 15.0  # s: a comment line, so proxies and clients know the stream lives
POLL = 1.0  # s: events another API process stored reach this one's clients this late
RETRY_MS = 1000
PAGE = 1000  # events read at a time
FILES_WAIT = 30.0  # s after a mission's end that its stream waits for `artifacts-ready`
# (the recorder runs at nice +10: in one full test run, 10 s after the end it had not said it yet)
# One SSE event as a client's parser sees it (the OpenAPI schema of a text/event-stream body):
# `data` the JSON of the message, `event` its kind (message, state, clearance, coverage, change), `id`.
SSE_EVENT = {"type": "object", "properties": {"data": {"type": "string"}, "event": {"type": "string"},
                                              "id": {"type": "string"}, "retry": {"type": "integer"}}}


def frame(data: str | bytes, event: str | None = None, id: int | None = None) -> bytes:
    """One SSE message. `data` is one line of JSON (compact JSON has no newline)."""
    text = data.decode() if isinstance(data, bytes) else data
    if "\n" in text or "\r" in text:
        text = json.dumps(json.loads(text), separators=(",", ":"))
    out = ""
    if event is not None:
        out += f"event: {event}\n"
    if id is not None:
        out += f"id: {id}\n"
    return (out + f"data: {text}\n\n").encode()


def event_frame(seq: int, e: MissionEvent) -> bytes:
    return frame(e.model_dump_json(), id=seq)


def parse_last_event_id(value: str | None) -> int | None:
    """The sequence number a client has seen; None if absent. Raises ValueError if it is no
    number this API gave out."""
    if value is None or value.strip() == "":
        return None
    n = int(value.strip())
    if n < 0:
        raise ValueError(value)
    return n


class Channel:
    """The fan-out of one followed mission to every stream of it in this process: one reader
    asks the database for what is new (once per wake-up or POLL, however many clients), and
    each stored event becomes its frame once; the streams read the frames from where each one
    is. Lives while it has streams (EventHub.channels)."""

    def __init__(self, store: Store, hub: EventHub, mission_id: str) -> None:
        self.store, self.hub, self.mission_id = store, hub, mission_id
        self.frames: list[tuple[int, bytes, str]] = []  # (seq, frame, kind), every stored event
        self.last = 0  # the seq of the newest frame
        self.created = None  # the mission's `created`: a new run (flown again) starts it over
        self.status: str | None = None
        self.stored_last = 0  # the mission's last_seq when last read
        self.gone = False  # deleted
        self.failure: BaseException | None = None  # the database's error: the streams end
        self.listeners: set[asyncio.Event] = set()
        self.ready = asyncio.Event()  # read once
        self._wake = hub.waiter(mission_id)
        self._latest: dict[str, tuple[int, bytes]] = {}  # kind -> (number, frame) last framed
        self._task = asyncio.get_running_loop().create_task(self._run())

    @classmethod
    def of(cls, store: Store, hub: EventHub, mission_id: str) -> Channel:
        """The mission's channel, made if none (or the one there failed)."""
        channel = hub.channels.get(mission_id)
        if channel is None or channel.failure is not None or channel.gone:
            channel = hub.channels[mission_id] = cls(store, hub, mission_id)
        return channel

    def leave(self, listener: asyncio.Event) -> None:
        self.listeners.discard(listener)
        if not self.listeners:
            if self.hub.channels.get(self.mission_id) is self:
                del self.hub.channels[self.mission_id]
            self.hub.release(self.mission_id, self._wake)
            self._task.cancel()

    def after(self, seq: int) -> list[tuple[int, bytes, str]]:
        i = bisect.bisect_right(self.frames, seq, key=lambda f: f[0])
        return self.frames[i:]

    @property
    def over(self) -> bool:
        """The mission has ended and every event of it is here."""
        return self.status in TERMINAL and self.stored_last <= self.last

    def latest_frame(self, kind: str, latest: tuple[int, bytes]) -> bytes:
        """The frame of a live message (`event: state`...), made once for all the streams."""
        known = self._latest.get(kind)
        if known is None or known[0] != latest[0]:
            known = self._latest[kind] = (latest[0], frame(latest[1], event=kind))
        return known[1]

    async def _run(self) -> None:
        try:
            while True:
                self._wake.clear()
                await self._read()
                self.ready.set()
                for listener in self.listeners:
                    listener.set()
                if self.gone:
                    return
                if self.status in TERMINAL and self.stored_last > self.last:
                    continue  # its end was stored since the read: fetch it
                try:
                    async with asyncio.timeout(POLL):  # another API process's events, this late
                        await self._wake.wait()
                except TimeoutError:
                    pass
        except asyncio.CancelledError:
            raise
        except BaseException as err:  # noqa: BLE001 - the streams end; clients reconnect
            self.failure = err
            self.ready.set()
            for listener in self.listeners:
                listener.set()

    async def _read(self) -> None:
        while True:
            events, m = await run_in_threadpool(self.store.follow, self.mission_id, self.last, PAGE)
            if m is None:
                self.gone = True
                return
            if self.created is not None and m.created != self.created:
                # Flown again: that run's events went with it; the new run's are read whole.
                self.frames, self.last, self.created = [], 0, None
                continue
            self.created, self.status, self.stored_last = m.created, m.status, m.last_seq
            for seq, e in events:
                self.frames.append((seq, event_frame(seq, e), e.kind))
                self.last = seq
            if len(events) < PAGE:
                return


async def stream(store: Store, hub: EventHub, states: LatestStates, mission_id: str, after: int,
                 states_hz: float = 0.0, clearances: LatestStates | None = None,
                 files_due: Callable[[], bool] = lambda: False,
                 coverage: LatestStates | None = None) -> AsyncIterator[bytes]:
    """The mission's events from `after` on, to its terminal event and, while `files_due()`
    (a recorder is recording it and has not closed its files), on to its `artifacts-ready`
    event, for at most FILES_WAIT seconds after the end."""
    hub.clients += 1
    wake = asyncio.Event()
    channel = Channel.of(store, hub, mission_id)
    channel.listeners.add(wake)
    try:
        await channel.ready.wait()
        async for chunk in _stream(channel, states, mission_id, after, states_hz,
                                   {"clearance": clearances, "coverage": coverage}, files_due, wake):
            yield chunk
    except UNAVAILABLE:
        return  # the client reconnects (retry:) with Last-Event-ID and gets every event once
    finally:
        hub.clients -= 1
        channel.leave(wake)


async def _stream(channel: Channel, states: LatestStates, mission_id: str, after: int,
                  states_hz: float, extras: dict[str, LatestStates | None],
                  files_due: Callable[[], bool], wake: asyncio.Event) -> AsyncIterator[bytes]:
    yield f"retry: {RETRY_MS}\n\n".encode()
    last = after
    state_period = 1.0 / states_hz if states_hz > 0 else None
    next_state = time.monotonic()
    sent_state = 0
    sent = dict.fromkeys(extras, 0)  # the number of each extra last sent
    next_keepalive = time.monotonic() + KEEPALIVE
    ended: float | None = None  # when this stream saw the mission's end
    next_check = 0.0  # after the end: when to ask again whether its files are closed
    ready = False  # it has sent the mission's artifacts-ready
    wake.set()  # what the channel holds already
    while True:
        now = time.monotonic()
        if wake.is_set() or (ended is not None and now >= next_check):
            wake.clear()
            if channel.failure is not None:
                raise channel.failure
            for seq, data, kind in channel.after(last):
                yield data
                last = seq
                next_keepalive = time.monotonic() + KEEPALIVE
                if kind in TERMINAL and ended is None:
                    ended = time.monotonic()
                ready = ready or kind == "artifacts-ready"
            if channel.gone:
                return  # deleted
            if channel.over and ended is None:
                ended = time.monotonic()
            if ended is not None:
                next_check = time.monotonic() + POLL
                if ready or time.monotonic() - ended > FILES_WAIT or not await run_in_threadpool(files_due):
                    return  # ended, and its files closed (or none coming)
        if state_period is not None and now >= next_state:
            # On a fixed grid (not "now + period"): the loop's own delays must not thin the
            # stream below the rate asked for; a tick missed is made up at once (unless the
            # stream fell a whole second behind: then it starts a new grid).
            next_state = next_state + state_period if now - next_state < 1.0 else now + state_period
            latest = states.get(mission_id)
            if latest is not None and latest[0] != sent_state:
                sent_state = latest[0]
                yield channel.latest_frame("state", latest)
            # The latest clearance and coverage update, each when it is new (a coverage update
            # carries its figures so far whole: the page needs no earlier one to show them).
            for kind, latest_of in extras.items():
                newest = latest_of.get(mission_id) if latest_of is not None else None
                if newest is not None and newest[0] != sent[kind]:
                    sent[kind] = newest[0]
                    yield channel.latest_frame(kind, newest)
        if now >= next_keepalive:
            next_keepalive = now + KEEPALIVE
            yield b": keepalive\n\n"
        deadline = min(next_keepalive, next_state if state_period is not None else next_keepalive,
                       next_check if ended is not None else next_keepalive)
        timeout = deadline - time.monotonic()
        if timeout > 0 and not wake.is_set():
            try:
                async with asyncio.timeout(timeout):
                    await wake.wait()
            except TimeoutError:
                pass
