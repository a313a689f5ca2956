"""The kinematics' side of the collision check on the bus. A block of states goes to the
collision service on the gate's own key (`gate/<id>/state`) before any of it is published; its
Clearances come back on `gate/<id>/clearance`, ending at the first state in contact, and only
the states up to there are then published on the mission's keys (services.kinematics.flight).
So a mission stops at the first state found in contact, exactly as `flyalong simulate` does,
and no listener sees a state that was never cleared.

The wait is bounded: a collision service that is not there, that has said it cannot check
this mission (an early verdict), or that does not answer within the timeout opens the gate
for the rest of the flight. The states it did not see are then counted against the verdict
(`unchecked`, services.kinematics.outcome), never taken as safe.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from services.messages import Clearance, DecodeError, RobotState, decode, encode

from .flight import Checked
from .mailbox import Mailbox
from .simulation import StateLine

FIRST_WAIT = 5.0  # s for the first Clearance (the collision world is built when the spec comes)
# s for each later one. A collision service that is gone (its token) or that said it cannot
# check opens the gate within a SLICE, so this bounds only a service that is there and silent;
# at 1 s a burst (twenty missions, the recorder's backlog holding every publisher back) made
# missions `unchecked` whose Clearances were merely late.
STEP_WAIT = 3.0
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
    check (`to_check`, the gate's state key), `result` waits for their Clearances. The lines
    of the block last sent are kept (`sent`): they are the bytes the flight publishes."""

    def __init__(self, box: Mailbox, checking: Callable[[], bool],
                 log: Callable[[str], None] = lambda _text: None,
                 first_wait: float = FIRST_WAIT, step_wait: float = STEP_WAIT,
                 to_check: Callable[[bytes], None] = lambda _payload: None) -> None:
        self.box = box
        self.checking = checking  # is a collision service alive?
        self.log = log
        self.first_wait, self.step_wait = first_wait, step_wait
        self.to_check = to_check
        self.active = checking()
        self.acknowledged = 0  # states whose Clearance came back
        self.sent: list[bytes] = []
        self._waited = False

    def send(self, block: Sequence[RobotState | StateLine]) -> None:
        self.sent = [s.line if isinstance(s, StateLine) else encode(s) for s in block]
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
        while True:
            if self.active and (why := self._why_not()):
                self._open(why)
            timeout = (self.step_wait if self._waited else self.first_wait) if self.active else 0.0
            line = self._next(timeout)
            if line is None:
                if self.active and not box.wake.is_set():
                    self._open(self._why_not() or
                               f"no Clearance for the state t={last.t:.3f} s within {timeout:g} s")
                return Checked(got, None, raw)
            self._waited = True
            seq = plain(line)
            if seq is None:
                try:
                    c = decode(Clearance, line)
                except DecodeError:
                    continue  # not a Clearance: not counted, not published
                got.append(c)
                seq = c.seq
                if c.in_collision:
                    raw.append(line)
                    self.acknowledged += 1
                    return Checked(got, c, raw)  # nothing past a contact is checked
            raw.append(line)
            self.acknowledged += 1
            if seq >= last.seq:
                return Checked(got, None, raw)

    def _why_not(self) -> str | None:
        """Why no Clearance will come (None: one may)."""
        if self.box.verdict is not None:
            return "the collision service cannot check this mission"
        return None if self.checking() else "the collision service is gone"

    def _next(self, timeout: float) -> bytes | None:
        """The next Clearance within `timeout`, in short waits so that a cancel (the mailbox's
        wake), a collision service gone or an early verdict ends the wait at once."""
        waited = 0.0
        while True:
            c = self.box.next_clearance(min(SLICE, timeout - waited) if timeout > waited else 0.0)
            if c is not None or waited >= timeout or self.box.wake.is_set():
                return c
            if self.active and self._why_not():
                return None
            waited += SLICE

    def _open(self, why: str) -> None:
        self.active = False
        self.log(f"flying on without waiting for the collision check: {why}")
