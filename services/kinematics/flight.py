"""Flying one mission: the simulation's states go out one by one, each through the collision
check's gate, and the flight stops at the first state found in contact or when asked to stop
(a cancel). The same loop runs in `flyalong simulate` (the gate is the checker, in process) and
in the kinematics service (the gate waits for the collision service's Clearance of the state).

Stopping at the first state in contact, not later, is what makes the two agree: once bodies
touch, the free-floating model no longer holds and every later state would be fiction.

Over the bus the Clearance of a state takes a round trip (~0.5-1 ms on a loaded machine, as long
as computing the next state): `fly_ahead` computes the next state while the last one is being
checked, and sends it only once that Clearance is in. Nothing goes out past a contact, and the
outcome is the one `fly` gives: when a contact comes for the state before the one computed
ahead, the simulation is flown again from its start to the contact (deterministic: the same
floats), so that its summary ends exactly there.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from services.messages import Clearance, MissionEvent, MissionSummary, Plan, RobotState, mission_event

from .simulation import Simulation

# (reason, detail) when the flight must stop now: ("cancelled", "by ..."), ("service-lost", ...)
StopRequest = Callable[[], tuple[str, str] | None]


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


def fly_ahead(sim: Simulation, out: Callable[[RobotState], None],
              gate: Callable[[RobotState], Clearance | None],
              stopping: StopRequest = lambda: None,
              pace: Callable[[float], None] = lambda _t: None,
              careful: Callable[[Clearance], bool] = lambda c: c.below_margin) -> Flown:
    """`fly`, with the next state computed while the gate checks the last one sent. After a
    Clearance that is `careful` (default: within the safety margin, where a contact may be
    next) the flight waits for each state's Clearance before computing on, as `fly` does, so a
    contact there costs no replay. A stop asked for while a state was computed ahead ends the
    flight at that state (sent and checked first), as if it had been asked a state later."""
    states = sim.states()
    pending: RobotState | None = None  # sent; its Clearance not taken yet
    lockstep = False  # the last Clearance was careful: wait for each before computing on
    try:
        for state in states:  # computed while `pending` was being checked
            if pending is not None:
                c = gate(pending)
                if c is not None and c.in_collision:
                    return Flown(replay_to(sim, pending.seq), c)  # `state` never goes out
                pending = None
                lockstep = c is not None and careful(c)
                if (stop := stopping()) is not None:
                    return _end_at(sim, state, out, gate, pace, stop)
            pace(state.t)
            out(state)
            if lockstep:
                c = gate(state)
                if c is not None and c.in_collision:
                    sim.stop()
                    return Flown(sim, c)
                lockstep = c is not None and careful(c)
            else:
                pending = state
            if (stop := stopping()) is not None:  # asked before the next state is computed
                if pending is not None:
                    return _end_at(sim, pending, None, gate, pace, stop)
                sim.stop(*stop)
                return Flown(sim, None)
        if pending is not None:  # the last state: the simulation has ended at it
            c = gate(pending)
            if c is not None and c.in_collision:
                sim.stop()
                return Flown(sim, c)
        return Flown(sim, None)
    finally:
        states.close()


def _end_at(sim: Simulation, state: RobotState, out: Callable[[RobotState], None] | None,
            gate: Callable[[RobotState], Clearance | None], pace: Callable[[float], None],
            stop: tuple[str, str]) -> Flown:
    """End the flight at `state`, the last computed: sent now (unless `out` is None: it went
    already), then checked; a contact there ends it as a contact does."""
    if out is not None:
        pace(state.t)
        out(state)
    c = gate(state)
    if c is not None and c.in_collision:
        sim.stop()
        return Flown(sim, c)
    sim.stop(*stop)
    return Flown(sim, None)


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


def running_event(plan: Plan, service: str, attempt: int = 1) -> MissionEvent:
    attempts = 1 + plan.retries
    return mission_event(plan.mission_id, "running", service, sim_time=0.0,
                         detail=f"{plan.duration:.3f} s at real-time factor {plan.realtime_factor:g}"
                         + (f" (attempt {attempt} of {attempts})" if attempts > 1 else ""),
                         attempt=attempt if attempts > 1 else None,
                         attempts=attempts if attempts > 1 else None)


def outcome_event(summary: MissionSummary, service: str) -> MissionEvent:
    """The terminal event of a flown mission: its status, failure and verdict, as decided."""
    f = summary.failure
    if f is None:
        return mission_event(summary.mission_id, summary.status, service, sim_time=summary.duration,
                             verdict=summary.verdict,
                             detail=f"max tracking error {summary.max_err_pos * 1e3:.3g} mm")
    return mission_event(summary.mission_id, summary.status, service, reason=f.reason,
                         sim_time=f.time, detail=f.detail, verdict=summary.verdict)
