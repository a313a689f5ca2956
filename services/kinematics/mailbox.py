"""What reaches a flying mission from the bus, sorted per mission: the collision service's
Clearances (on the gate's key, a block's in one payload), its word that it is behind but
working (CheckProgress, in the same queue: either ends a wait) and verdict, cancel requests,
and an end another service declared. Pure: the service feeds it what its subscriptions deliver (from
Zenoh's callback threads: put() only sorts and queues), the mission threads read it."""

from __future__ import annotations

import queue
import threading
import time
from collections import OrderedDict
from collections.abc import Callable

from services.messages import (
    CancelRequest,
    CheckProgress,
    CollisionSummary,
    DecodeError,
    Keys,
    MissionEvent,
    decode,
    lines,
)

CANCEL_MEMORY = 60.0  # s a cancel waits for its mission's plan (then it is forgotten)


class Mailbox:
    """One mission's: clearances in order, the verdict if the collision service gave one up
    front (it cannot check this mission), and the stop signal (cancel or shutdown)."""

    def __init__(self, mission_id: str) -> None:
        self.mission_id = mission_id
        # Clearance lines as they came, and the collision service's CheckProgress among them
        self.clearances: queue.Queue[bytes | CheckProgress] = queue.Queue()
        self.verdict: CollisionSummary | None = None
        self.wake = threading.Event()  # set by a cancel: pacing waits end at once
        self.cancel: CancelRequest | None = None
        # The mission's outcome, declared by another service while it flew here (the monitor
        # that took a liveliness lapse for a death): the flight stops and says nothing more.
        self.ended: MissionEvent | None = None
        # Why this service lost the mission (None: it did not): cut off from the bus, its token
        # dropped by the router, so the rest of the system has ended it `service-lost`.
        self.lost: str | None = None

    def next_clearance(self, timeout: float) -> bytes | CheckProgress | None:
        """The next Clearance's line (or word of progress), waiting at most `timeout` s (None:
        none came)."""
        try:
            return self.clearances.get(timeout=timeout) if timeout > 0 else self.clearances.get_nowait()
        except queue.Empty:
            return None


class Mailboxes:
    """Sorts bus messages to the mailboxes of the missions being flown here. Duck-types the
    bus's Inbox (`put(Received)`), so a subscription can deliver into it directly."""

    def __init__(self, keys: Keys, clock: Callable[[], float] = time.monotonic) -> None:
        self.keys = keys
        self.clock = clock
        self.lock = threading.Lock()
        self.open: dict[str, Mailbox] = {}
        self.cancels: OrderedDict[str, tuple[float, CancelRequest]] = OrderedDict()

    def put(self, item: object) -> None:
        key, payload = getattr(item, "key", None), getattr(item, "payload", None)
        if not isinstance(key, str) or not isinstance(payload, bytes):
            return
        gate = self.keys.parse_gate(key)
        if gate is not None:
            with self.lock:
                box = self.open.get(gate[0])
            if box is None:
                return
            if gate[1] == "clearance":
                for line in lines(payload):
                    box.clearances.put(line)
            elif gate[1] == "progress":
                try:
                    progress = decode(CheckProgress, payload)
                except DecodeError:
                    return
                if progress.mission_id == gate[0]:
                    box.clearances.put(progress)
            return
        parsed = self.keys.parse_mission(key)
        if parsed is None:
            return
        mid, topic = parsed
        with self.lock:
            box = self.open.get(mid)
            if topic == "verdict":
                if box is not None:
                    try:
                        box.verdict = decode(CollisionSummary, payload)
                    except DecodeError:
                        pass
            elif topic == "cancel":
                try:
                    request = decode(CancelRequest, payload)
                except DecodeError:
                    return
                if request.mission_id != mid:
                    return
                if box is not None:
                    box.cancel = request
                    box.wake.set()
                self.cancels[mid] = (self.clock(), request)
                while len(self.cancels) > 1024:
                    self.cancels.popitem(last=False)

    def pending_cancel(self, mission_id: str) -> CancelRequest | None:
        """A cancel that came for this mission before it started here (and is still fresh)."""
        with self.lock:
            got = self.cancels.get(mission_id)
        if got is None or self.clock() - got[0] > CANCEL_MEMORY:
            return None
        return got[1]

    def open_for(self, mission_id: str) -> Mailbox:
        """The mission's mailbox, from now on fed; a cancel that came before is in it."""
        early = self.pending_cancel(mission_id)
        with self.lock:
            box = self.open[mission_id] = Mailbox(mission_id)
            self.cancels.pop(mission_id, None)
        if early is not None:
            box.cancel = early
            box.wake.set()
        return box

    def end(self, event: MissionEvent) -> bool:
        """The mission ended elsewhere: its flight here (if any) stops; True if there was one."""
        with self.lock:
            box = self.open.get(event.mission_id)
            if box is not None:
                box.ended = event
                box.wake.set()
        return box is not None

    def lose(self, detail: str) -> list[str]:
        """Every flight here stops (`Mailbox.lost`): the missions flying, by id."""
        with self.lock:
            for box in self.open.values():
                box.lost = detail
                box.wake.set()
            return list(self.open)

    def forget_cancel(self, mission_id: str) -> None:
        with self.lock:
            self.cancels.pop(mission_id, None)

    def close(self, mission_id: str) -> None:
        with self.lock:
            self.open.pop(mission_id, None)

    def wake_all(self) -> None:
        with self.lock:
            for box in self.open.values():
                box.wake.set()
