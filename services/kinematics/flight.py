"""Flying one mission: the simulation's states go out through the collision check's gate, and
the flight stops at the first state found in contact or when asked to stop (a cancel). `fly`
is the loop of `flyalong simulate` (the gate is the checker, in process, a state at a time);
`fly_blocks` is the kinematics service's, over the bus.

Stopping at the first state in contact, not later, is what makes the two agree: once bodies
touch, the free-floating model no longer holds and every later state would be fiction.

Over the bus a check is a round trip, and each message costs every listener a wake-up, a
callback and a decode: a state a message would cost the whole system ~2 ms of CPU a state
(docs/decisions/0022-blocks-through-the-gate.md). So `fly_blocks` sends states to the check in
blocks (up to BLOCK, at most SPAN of wall time apart when paced), computes the next block while
one is being checked, and publishes a block only once its Clearances are in: up to the first
state in contact, and nothing after it. The outcome is the one `fly` gives: when the contact is
at a state before the last one computed, the simulation is flown again from its start to the
contact (deterministic: the same floats), so that its summary ends exactly there. Within the
safety margin the flight goes a state at a time, computing nothing ahead (no replay where a
contact may be next). """

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

from services.messages import Clearance, MissionEvent, MissionSummary, Plan, RobotState, mission_event

from .simulation import Simulation

# (reason, detail) when the flight must stop now: ("cancelled", "by ..."), ("service-lost", ...)
StopRequest = Callable[[], tuple[str, str] | None]
BLOCK = 64  # states a block, at most: ~3 ms of the check's work, ~20 KB on the bus
SPAN = 0.05  # s of wall time a paced block spans (about what a live view lags by)


def fly(sim: Simulation, out: Callable[[RobotState], None],
        gate: Callable[[RobotState], Clearance | None] = lambda _s: None,
        stopping: StopRequest = lambda: None,
        pace: Callable[[float], None] = lambda _t: None) -> Clearance | None:
    """Fly `sim` to its end; returns the first Clearance in contact, if the flight stopped at
    one. `pace(t)` waits until the state at simulated time t is due (it may return early when
    a stop is asked for); `out` publishes a state; `gate` gives its Clearance (None: unchecked)."""
    states = sim.states()
    try:
        for state in states:
            pace(state.t)
            out(state)
            clearance = gate(state)
            if clearance is not None and clearance.in_collision:
                sim.stop()
                return clearance
            # Asked before the next state is computed: the mission ends at the one just sent.
            stop = stopping()
            if stop is not None:
                sim.stop(*stop)
                return None
        return None
    finally:
        states.close()


@dataclass
class Flown:
    sim: Simulation  # whose summary is the mission's: the one flown, or its replay to a contact
    contact: Clearance | None  # the first Clearance in contact, if the flight stopped at one


@dataclass
class Checked:
    """What the check said of a block: its Clearances' lines as they came (published as they
    are), ending at the first in contact (a late one of an earlier block counts too); decoded,
    those that change the flight (in contact or within the margin: a plain one need not be).
    Fewer lines than states: the gate is open (no check, or not all of it)."""

    clearances: list[Clearance]
    contact: Clearance | None
    lines: list[bytes] = field(default_factory=list)


class Checks(Protocol):
    """The collision check of one flight, a block at a time: `send` hands it a block (it may
    work on it while the next is computed), `result` waits for what it found. At most one
    block is out at a time."""

    def send(self, block: list[RobotState]) -> None: ...

    def result(self, block: list[RobotState]) -> Checked: ...


def fly_blocks(sim: Simulation, out: Callable[[list[RobotState], Checked], None], checks: Checks,
               stopping: StopRequest = lambda: None,
               pace: Callable[[float], None] = lambda _t: None,
               careful: Callable[[Clearance], bool] = lambda c: c.below_margin,
               size: int = BLOCK, span: float = math.inf, lines: bool = False) -> Flown:
    """Fly `sim` to its end in checked blocks. `out(states, checked)` publishes the states that
    cleared (then their Clearances); `pace(t)` waits until the state at simulated time t is due
    (a block goes out when its last state is); a block ends at `size` states, or at its first
    state `span` simulated seconds or more after its first (SPAN × the real-time factor).
    After a Clearance that is `careful` (default: within the safety margin) blocks are of one
    state, sent only once the one before is cleared. A stop asked for while a block was
    computed ahead ends the flight at that block's end (checked and published first), as if
    it had been asked a block later. `lines`: the states as the bus carries them (StateLine:
    seq, t and bytes, Simulation.lines), for a flight that only sends them on."""
    states = sim.lines() if lines else sim.states()
    done = [-1, -1]  # seq of the last state computed, of the last published
    lockstep = [False]

    def take(n: int) -> list[RobotState]:
        block: list[RobotState] = []
        for s in states:
            block.append(s)
            if len(block) >= n or s.t - block[0].t >= span:
                break
        if block:
            done[0] = block[-1].seq
        return block

    def settle(block: list[RobotState]) -> Flown | None:
        """Take the block's check, publish what cleared; the end of the flight at a contact."""
        checked = checks.result(block)
        contact = checked.contact
        cleared = block if contact is None else [s for s in block if s.seq <= contact.seq]
        if cleared:
            pace(cleared[-1].t)
            done[1] = cleared[-1].seq
        if cleared or checked.lines:
            out(cleared, checked)
        if contact is not None:
            if done[1] == done[0] or done[1] < 0:
                sim.stop()
                return Flown(sim, contact)
            return Flown(replay_to(sim, done[1]), contact)
        lockstep[0] = any(careful(c) for c in checked.clearances)
        return None

    def stop_at_end(ahead: list[RobotState], stop: tuple[str, str]) -> Flown:
        if ahead:
            checks.send(ahead)
            if (ended := settle(ahead)) is not None:
                return ended
        sim.stop(*stop)
        return Flown(sim, None)

    pending: list[RobotState] = []  # sent to the check; its result not taken yet
    try:
        while True:
            if pending and lockstep[0]:  # nothing is computed before this one is cleared
                if (ended := settle(pending)) is not None:
                    return ended
                pending = []
                if (stop := stopping()) is not None:
                    return stop_at_end([], stop)
            block = take(1 if lockstep[0] else size)  # while `pending` is being checked
            if pending:
                if (ended := settle(pending)) is not None:
                    return ended
                pending = []
                if (stop := stopping()) is not None:
                    return stop_at_end(block, stop)
            if not block:  # the simulation has ended (its plan done, or failed)
                return Flown(sim, None)
            checks.send(block)
            pending = block
    finally:
        states.close()


def replay_to(sim: Simulation, seq: int) -> Simulation:
    """A fresh simulation of the same plan flown to its state `seq` and stopped there, as `fly`
    stops at a contact: its summary is the one the flight would have had, had it not computed
    ahead. Its wall time is the flight's."""
    again = Simulation(sim.plan, sim.robot)
    states = again.states()
    try:
        for state in states:
            if state.seq >= seq:
                again.stop()
                break
    finally:
        states.close()
    again.wall_time = sim.wall_time
    return again


def running_event(plan: Plan, service: str, attempt: int = 1, unchecked: str = "") -> MissionEvent:
    """The flight starts (activity `flying`); `unchecked`: why it flies without a check."""
    attempts = 1 + plan.retries
    return mission_event(plan.mission_id, "running", service, sim_time=0.0,
                         detail=f"{plan.duration:.3f} s at real-time factor {plan.realtime_factor:g}"
                         + (f" (attempt {attempt} of {attempts})" if attempts > 1 else "")
                         + (f"; {unchecked}: flown unchecked" if unchecked else ""),
                         attempt=attempt if attempts > 1 else None,
                         attempts=attempts if attempts > 1 else None, activity="flying")


def outcome_event(summary: MissionSummary, service: str) -> MissionEvent:
    """The terminal event of a flown mission: its status, failure and verdict, as decided."""
    f = summary.failure
    if f is None:
        return mission_event(summary.mission_id, summary.status, service, sim_time=summary.duration,
                             verdict=summary.verdict,
                             detail=f"max tracking error {summary.max_err_pos * 1e3:.3g} mm")
    return mission_event(summary.mission_id, summary.status, service, reason=f.reason,
                         sim_time=f.time, detail=f.detail, verdict=summary.verdict)
