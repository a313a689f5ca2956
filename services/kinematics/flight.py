"""Flying one mission: the simulation's states go out one by one, each through the collision
check's gate, and the flight stops at the first state found in contact or when asked to stop
(a cancel). The same loop runs in `flyalong simulate` (the gate is the checker, in process) and
in the kinematics service (the gate waits for the collision service's Clearance of the state).

Stopping at the first state in contact, not later, is what makes the two agree: once bodies
touch, the free-floating model no longer holds and every later state would be fiction.
"""

from __future__ import annotations

from collections.abc import Callable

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
