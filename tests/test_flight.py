"""Flying a mission through a gate (services.kinematics.flight.fly): the flight stops at the
first state the gate finds in contact, or when asked, and the summary ends at that state."""

from __future__ import annotations

import itertools
import math

import pytest

from services.kinematics import Simulation, fly, unchecked
from services.kinematics.flight import fly_ahead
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


def _same(a, b) -> None:
    """Two summaries equal but for the wall time (and the speed figured from it)."""
    skip = {"wall_time", "steps_per_second"}
    assert a.model_dump(exclude=skip) == b.model_dump(exclude=skip)


def one_flight(plan, chaser, ahead: bool, contact_at: float, careful_from: float, **kw):
    """A flight through `fly` or `fly_ahead`, with a gate that finds contact from `contact_at`
    and within the margin from `careful_from`: (what it sent, the contact, the simulation
    whose summary is the mission's, what happened in order, the simulation flown)."""
    sim = Simulation(plan, chaser)
    out: list[RobotState] = []
    order: list[tuple[str, int]] = []  # ("sent" | "checked", seq)

    def gate(s: RobotState) -> Clearance:
        order.append(("checked", s.seq))
        c = clearance(s, s.t >= contact_at)
        return c.model_copy(update={"below_margin": c.below_margin or s.t >= careful_from})

    def send(s: RobotState) -> None:
        order.append(("sent", s.seq))
        out.append(s)

    if ahead:
        flown = fly_ahead(sim, send, gate, **kw)
        return out, flown.contact, flown.sim, order, sim
    return out, fly(sim, send, gate, **kw), sim, order, sim


def lockstep_and_ahead(plan, chaser, contact_at: float, careful_from: float = math.inf, **kw):
    return [one_flight(plan, chaser, ahead, contact_at, careful_from, **kw) for ahead in (False, True)]


@pytest.mark.parametrize("careful_from", [math.inf, 2.5])
def test_computing_ahead_ends_at_the_same_contact_with_the_same_summary(plan, chaser, careful_from):
    """A contact found for the state before the one computed ahead: that one never goes out,
    and the summary (a replay to the contact, or no replay when the margin made the flight
    wait state by state) is the lock-step flight's, field for field."""
    (out, contact, sim, _, _), (out2, contact2, sim2, order, flew) = lockstep_and_ahead(
        plan, chaser, 3.0, careful_from)
    assert out2 == out and contact2 == contact and contact.t == out[-1].t
    assert (sim2 is not flew) == math.isinf(careful_from)  # a replay only without the margin's warning
    _same(sim2.summary(unchecked(0.05, "test"), contact2), sim.summary(unchecked(0.05, "test"), contact))
    # Never a state sent before the Clearance of the one before it came.
    sent = [seq for what, seq in order if what == "sent"]
    for before, after in itertools.pairwise(sent):
        assert order.index(("checked", before)) < order.index(("sent", after))


def test_computing_ahead_flies_a_clear_mission_as_lockstep(plan, chaser):
    (out, contact, sim, _, _), (out2, contact2, sim2, _, flew) = lockstep_and_ahead(
        plan, chaser, math.inf)
    assert out2 == out and contact is contact2 is None and sim2 is flew
    assert out[-1].t == plan.duration
    _same(sim2.summary(unchecked(0.05, "test")), sim.summary(unchecked(0.05, "test")))


def test_a_stop_while_computing_ahead_ends_at_the_state_computed_sent_and_checked(plan, chaser):
    asked: list[int] = []
    sim = Simulation(plan, chaser)
    out: list[RobotState] = []
    checked: list[int] = []

    def gate(s: RobotState) -> Clearance:
        checked.append(s.seq)
        if s.t >= 2.0 and not asked:
            asked.append(s.seq)  # the cancel comes while the next state is being computed
        return clearance(s, False)

    flown = fly_ahead(sim, out.append, gate, stopping=lambda: ("cancelled", "by test") if asked else None)
    summary = flown.sim.summary(unchecked(0.05, "test"))
    assert flown.sim is sim and checked == [s.seq for s in out]
    assert out[-1].seq > asked[0] and out[-2].seq == asked[0]  # one state later, not more
    assert summary.status == "cancelled" and summary.failure.time == out[-1].t == summary.duration
    assert summary.states == len(out) and summary.steps == out[-1].seq
