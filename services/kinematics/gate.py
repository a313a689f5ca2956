"""The kinematics' side of the collision check on the bus: each state waits for its Clearance
before the next is computed, so a mission stops at the first state found in contact, exactly
as `flyalong simulate` does (services.kinematics.flight).

The wait is bounded: a collision service that is not there, that has said it cannot check
this mission (an early verdict), or that does not answer within the timeout opens the gate
for the rest of the flight. The states it did not see are then counted against the verdict
(`unchecked`, services.kinematics.outcome), never taken as safe.
"""

from __future__ import annotations

from collections.abc import Callable

from services.messages import Clearance, RobotState

from .mailbox import Mailbox

FIRST_WAIT = 5.0  # s for the first Clearance (the collision world is built when the spec comes)
# s for each later one. A collision service that is gone (its token) or that said it cannot
# check opens the gate within a SLICE, so this bounds only a service that is there and silent;
# at 1 s a burst (twenty missions, the recorder's backlog holding every publisher back) made
# missions `unchecked` whose Clearances were merely late.
STEP_WAIT = 3.0
SLICE = 0.05  # s: a cancel, a collision service gone or an early verdict is noticed within this


class ClearanceGate:
    def __init__(self, box: Mailbox, checking: Callable[[], bool],
                 log: Callable[[str], None] = lambda _text: None,
                 first_wait: float = FIRST_WAIT, step_wait: float = STEP_WAIT) -> None:
        self.box = box
        self.checking = checking  # is a collision service alive?
        self.log = log
        self.first_wait, self.step_wait = first_wait, step_wait
        self.active = checking()
        self.acknowledged = 0  # states whose Clearance came back
        self._waited = False

    def __call__(self, state: RobotState) -> Clearance | None:
        """The Clearance of `state` (a late contact of an earlier state counts as well), or
        None once the gate is open and nothing in contact came."""
        box = self.box
        contact: Clearance | None = None
        while True:
            if self.active and (why := self._why_not()):
                self._open(why)
            timeout = (self.step_wait if self._waited else self.first_wait) if self.active else 0.0
            c = self._next(timeout)
            if c is None:
                if self.active and not box.wake.is_set():
                    self._open(self._why_not() or
                               f"no Clearance for the state t={state.t:.3f} s within {timeout:g} s")
                return contact
            if c.in_collision and contact is None:
                contact = c
            if c.seq >= state.seq:
                self._waited = True
                self.acknowledged += 1
                return contact or c

    def _why_not(self) -> str | None:
        """Why no Clearance will come (None: one may)."""
        if self.box.verdict is not None:
            return "the collision service cannot check this mission"
        return None if self.checking() else "the collision service is gone"

    def _next(self, timeout: float) -> Clearance | None:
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
        self.log(f"{self.box.mission_id}: flying on without waiting for the collision check: {why}")
