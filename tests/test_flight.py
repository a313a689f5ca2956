"""Flying a mission through a gate (services.kinematics.flight.fly): the flight stops at the
first state the gate finds in contact, or when asked, and the summary ends at that state."""

from __future__ import annotations

import pytest

from services.kinematics import Simulation, fly, unchecked
from services.messages import Clearance, PairDistance, RobotState
from services.planner import build_plan

from .conftest import short_paper


@pytest.fixture(scope="module")
def plan(chaser, paper_spec):
    return build_plan(short_paper(paper_spec, rate_hz=200.0), chaser)


def clearance(state: RobotState, in_contact: bool) -> Clearance:
    d = -0.001 if in_contact else 0.2
    pair = PairDistance(a="a", b="b", distance=d, point_a=[0, 0, 0], point_b=[0, 0, 0])
    return Clearance(mission_id=state.mission_id, seq=state.seq, t=state.t, min_distance=d,
                     closest=pair, in_collision=in_contact, below_margin=in_contact,
                     closest_pairs=[pair])


def test_the_flight_stops_at_the_first_state_in_contact(plan, chaser):
    sim = Simulation(plan, chaser)
    out: list[RobotState] = []
    contact = fly(sim, out.append, lambda s: clearance(s, s.t >= 3.0))
    assert contact is not None and contact.t == out[-1].t == min(s.t for s in out if s.t >= 3.0)
    summary = sim.summary(unchecked(0.05, "test"), contact)
    assert summary.states == len(out) and summary.duration == out[-1].t
    f = summary.failure
    assert (summary.status, f.reason, f.time) == ("failed", "collision", contact.t)
    # Nothing was computed past the stop: the steps end at the state that went out.
    assert summary.steps == out[-1].seq


def test_a_stop_request_ends_the_flight_at_the_state_just_sent(plan, chaser):
    sim = Simulation(plan, chaser)
    out: list[RobotState] = []
    fly(sim, out.append, stopping=lambda: ("cancelled", "by test") if out and out[-1].t >= 2.0 else None)
    summary = sim.summary(unchecked(0.05, "test"))
    assert summary.status == "cancelled" and summary.failure.time == out[-1].t == 2.0
    assert summary.failure.detail == "by test"


def test_an_ungated_flight_flies_to_the_end(plan, chaser):
    sim = Simulation(plan, chaser)
    paced: list[float] = []
    out: list[RobotState] = []
    assert fly(sim, out.append, pace=paced.append) is None
    assert paced == [s.t for s in out] and out[-1].t == plan.duration
    assert sim.summary(unchecked(0.05, "test")).status == "completed"
