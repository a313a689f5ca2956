"""The kinematics' side of the collision check on the bus. A block of states goes to the
collision service on the gate's own key (`gate/<id>/state`) before any of it is published; its
Clearances come back on `gate/<id>/clearance`, ending at the first state in contact, and only
the states up to there are then published on the mission's keys (services.kinematics.flight).
So a mission stops at the first state found in contact, exactly as `flyalong simulate` does,
and no listener sees a state that was never cleared.

The wait is back-pressure, not a timeout: the flight goes no faster than the check, for as long
as the collision service is alive and making progress on this mission: its Clearances, or its
word that it is behind but working (CheckProgress on `gate/<id>/progress`, about once a second
while it has a backlog). The gate opens for the rest of the flight only when no check will
come: the collision service is gone (its liveliness token), it has said it cannot check this
mission (an early verdict), or nothing at all came from it for STUCK_WAIT (a stalled or stuck
checker). The states it did not see are then counted against the verdict (`unchecked`,
services.kinematics.outcome), never taken as safe, and `opened` says why.
(docs/decisions/0046-the-gate-waits-while-the-check-progresses.md)
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence

from services.messages import (
    CheckProgress,
    Clearance,
    CollisionSummary,
    DecodeError,
    RobotState,
    decode,
    encode,
)

from .activity import Activities
from .flight import Checked
from .mailbox import Mailbox
from .simulation import StateLine

# s without a Clearance or a CheckProgress of this mission, the collision service alive, before
# the gate gives up on it: a checker stalled that long is stuck. Long, because a check that is
# merely behind says so every second; a SIGSTOP of a few seconds, a burst of fifty missions or a
# recorder holding every publisher back are waited out.
STUCK_WAIT = 30.0
SLICE = 0.05  # s: a cancel, a collision service gone or an early verdict is noticed within this
# How the serializer writes a Clearance neither in contact nor within the margin (compact JSON,
# its fields in their declared order; a quote inside a string is escaped, so these bytes are
# the fields themselves).
_CLEAR = (b'"in_collision":false', b'"below_margin":false')
_SEQ = b'"seq":'


def plain(line: bytes) -> int | None:
    """The seq of a Clearance line that says, once each, neither in contact nor within the
    margin: read without decoding (~0.5 us, not ~9: nearly all of a mission's). None for
    anything else, which is decoded."""
    if any(line.count(flag) != 1 for flag in _CLEAR) or line.count(b'"in_collision"') != 1 \
            or line.count(b'"below_margin"') != 1 or line.count(_SEQ) != 1:
        return None
    start = line.index(_SEQ) + len(_SEQ)
    digits = line[start:line.find(b",", start)]
    return int(digits) if digits.isdigit() else None


class ClearanceGate:
    """services.kinematics.flight.Checks over the bus: `send` puts a block of states to the
    check (`to_check`, the gate's state key), `result` waits for their Clearances, `verdict`
    for the check's verdict at the end. The lines of the block last sent are kept (`sent`):
    they are the bytes the flight publishes. `activity` is told when the flight waits for the
    check and flies on again."""

    def __init__(self, box: Mailbox, checking: Callable[[], bool],
                 log: Callable[[str], None] = lambda _text: None,
                 stuck_wait: float = STUCK_WAIT,
                 to_check: Callable[[bytes], None] = lambda _payload: None,
                 activity: Activities | None = None,
                 clock: Callable[[], float] = time.monotonic,
                 stopping: Callable[[], bool] = lambda: False) -> None:
        self.box = box
        self.checking = checking  # is a collision service alive?
        self.log = log
        self.stuck_wait = stuck_wait
        self.to_check = to_check
        self.activity = activity if activity is not None else Activities(clock=clock)
        self.clock = clock
        self.stopping = stopping  # the service stops: no waiting for a verdict
        self.active = checking()
        self.opened: str | None = None if self.active else "no collision service was running"
        self.acknowledged = 0  # states whose Clearance came back
        self.sent: list[bytes] = []
        self.sent_at = self.heard = clock()  # when the last block went; the last word came
        self.progress: CheckProgress | None = None  # the collision service's last word of it

    def send(self, block: Sequence[RobotState | StateLine]) -> None:
        self.sent = [s.line if isinstance(s, StateLine) else encode(s) for s in block]
        self.sent_at = self.clock()
        self.to_check(b"\n".join(self.sent))

    def result(self, block: list[RobotState]) -> Checked:
        """The Clearances of `block` (a late contact of an earlier state counts as well), up to
        the first in contact; once the gate is open, only what has come by now. Decoded (in
        `clearances`): those in contact or within the margin; a plain one (`plain`) only needs
        to be there, and its line is published as it is."""
        box = self.box
        last = block[-1]
        got: list[Clearance] = []
        raw: list[bytes] = []
        waited = False
        try:
            while True:
                if self.active and (why := self._why_not()):
                    self._open(why)
                item = box.next_clearance(0.0)
                if item is None:
                    if not self.active or box.wake.is_set():
                        return Checked(got, None, raw)
                    if not waited:
                        waited = True
                        self.activity.now("waiting-for-check", self._waiting_for(last.t), last.t)
                    item = self._next()
                    if item is None:
                        quiet = self.clock() - max(self.heard, self.sent_at)
                        if quiet >= self.stuck_wait:
                            self._open(f"no Clearance and no word from the collision service for "
                                       f"{quiet:.0f} s: it is stuck")
                        continue  # the gate may have opened, or a cancel came: looked at above
                if isinstance(item, CheckProgress):
                    self.heard, self.progress = self.clock(), item
                    if waited:
                        self.activity.now("waiting-for-check", self._waiting_for(last.t), last.t)
                    continue
                self.heard = self.clock()
                seq = plain(item)
                if seq is None:
                    try:
                        c = decode(Clearance, item)
                    except DecodeError:
                        continue  # not a Clearance: not counted, not published
                    got.append(c)
                    seq = c.seq
                    if c.in_collision:
                        raw.append(item)
                        self.acknowledged += 1
                        return Checked(got, c, raw)  # nothing past a contact is checked
                raw.append(item)
                self.acknowledged += 1
                if seq >= last.seq:
                    return Checked(got, None, raw)
        finally:
            if waited:
                self.activity.now("flying", "", last.t)

    def verdict(self) -> CollisionSummary | str:
        """The collision check's verdict (the kinematics has asked for it: it comes into the
        mailbox, as a reply or published), waited for as a block's Clearances are: as long as
        the collision service lives and is heard from. A reason instead when none will come."""
        box = self.box
        self.activity.now("waiting-for-verdict", "the flight is over: its verdict is asked for")
        asked = self.clock()
        while box.verdict is None:
            if box.ended is not None or self.stopping():
                return "the mission ended elsewhere, or the service stopped"
            if not self.checking():
                return "the collision service is gone"
            item = box.next_clearance(SLICE)
            if item is not None:  # a word (a late Clearance is one too: it is there, working)
                self.heard = self.clock()
                if isinstance(item, CheckProgress):
                    self.progress = item
            elif box.verdict is None and \
                    (quiet := self.clock() - max(self.heard, asked)) >= self.stuck_wait:
                return f"the collision service gave no verdict and no word for {quiet:.0f} s"
            self.activity.tick()
        return box.verdict

    def _waiting_for(self, t: float) -> str:
        p = self.progress
        behind = f": the collision service is {p.backlog} messages behind" \
            if p is not None and self.heard >= self.sent_at else ""
        return f"waiting for the collision check of the states to t={t:.2f} s{behind}"

    def _why_not(self) -> str | None:
        """Why no Clearance will come (None: one may)."""
        if self.box.verdict is not None:
            return "the collision service cannot check this mission" + \
                (f" ({self.box.verdict.detail})" if self.box.verdict.detail else "")
        return None if self.checking() else "the collision service is gone"

    def _next(self) -> bytes | CheckProgress | None:
        """What comes within a SLICE (so that a cancel, a collision service gone, an early
        verdict or the stuck bound is looked at again at once)."""
        item = self.box.next_clearance(SLICE)
        if item is None:
            self.activity.tick()
        return item

    def _open(self, why: str) -> None:
        self.active = False
        self.opened = why
        self.log(f"flying on without waiting for the collision check: {why}")
