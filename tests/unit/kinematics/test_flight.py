"""Flying a mission through a gate (services.kinematics.flight.fly): the flight stops at the
first state the gate finds in contact, or when asked, and the summary ends at that state."""

from __future__ import annotations

import itertools
import math

import pytest

from services.kinematics import Simulation, fly, unchecked
from services.kinematics.flight import BLOCK, Checked, fly_blocks
from services.messages import Clearance, PairDistance, RobotState
from services.planner import build_plan
from tests.support.missions import same, short_paper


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


class Checks:
    """fly_blocks' check in process: a gate function run on each state of a block in turn, up
    to the first contact; `order` says what happened, ("sent" | "checked" | "out", seq)."""

    def __init__(self, gate, order: list[tuple[str, int]]) -> None:
        self.gate, self.order = gate, order
        self.blocks: list[int] = []

    def send(self, block: list[RobotState]) -> None:
        self.order.append(("sent", block[0].seq))  # a block goes to the check as one message
        self.blocks.append(len(block))

    def result(self, block: list[RobotState]) -> Checked:
        got: list[Clearance] = []
        for s in block:
            self.order.append(("checked", s.seq))
            got.append(self.gate(s))
            if got[-1].in_collision:
                return Checked(got, got[-1])
        return Checked(got, None)


def one_flight(plan, chaser, blocks: bool, contact_at: float, careful_from: float, **kw):
    """A flight through `fly` or `fly_blocks`, with a gate that finds contact from `contact_at`
    and within the margin from `careful_from`: (what it published, the contact, the simulation
    whose summary is the mission's, what happened in order, the simulation flown, the checks)."""
    sim = Simulation(plan, chaser)
    out: list[RobotState] = []
    order: list[tuple[str, int]] = []

    def gate(s: RobotState) -> Clearance:
        c = clearance(s, s.t >= contact_at)
        return c.model_copy(update={"below_margin": c.below_margin or s.t >= careful_from})

    if blocks:
        checks = Checks(gate, order)

        def publish(states: list[RobotState], checked: Checked) -> None:
            order.extend(("out", s.seq) for s in states)
            out.extend(states)

        flown = fly_blocks(sim, publish, checks, **kw)
        _checked_before_out(order)
        return out, flown.contact, flown.sim, order, sim, checks
    return out, fly(sim, out.append, gate, **kw), sim, order, sim, None


def lockstep_and_blocks(plan, chaser, contact_at: float, careful_from: float = math.inf, **kw):
    return [one_flight(plan, chaser, blocks, contact_at, careful_from, **kw) for blocks in (False, True)]


def _checked_before_out(order: list[tuple[str, int]]) -> None:
    """Every state published was checked first; no block went to the check before the one
    before it was cleared (nothing is sent past a contact)."""
    for what, seq in order:
        if what == "out":
            assert order.index(("checked", seq)) < order.index(("out", seq))
    at = [i for i, (what, _) in enumerate(order) if what == "sent"]
    for i, j in itertools.pairwise(at):  # the block before a send was checked whole by then
        assert any(what == "checked" for what, _ in order[i:j])
        assert all(what != "checked" or order.index(("checked", seq)) < j for what, seq in order[i:j])
        assert order[j - 1][0] == "out"


@pytest.mark.parametrize("careful_from", [math.inf, 1.0])
def test_blocks_end_at_the_same_contact_with_the_same_summary(plan, chaser, careful_from):
    """A contact inside a block: the states after it never go out, and the summary (a replay
    to the contact, or none when the margin made the flight go a state at a time from a block
    before: 64 states at 50 Hz here) is the lock-step flight's, field for field."""
    (out, contact, sim, _, _, _), (out2, contact2, sim2, order, flew, checks) = lockstep_and_blocks(
        plan, chaser, 3.0, careful_from)
    assert out2 == out and contact2 == contact and contact.t == out[-1].t
    assert (sim2 is not flew) == math.isinf(careful_from)  # a replay only without the margin's warning
    same(sim2.summary(unchecked(0.05, "test"), contact2), sim.summary(unchecked(0.05, "test"), contact))
    if not math.isinf(careful_from):  # within the margin: one state a block
        assert checks.blocks[-5:] == [1] * 5


def test_blocks_fly_a_clear_mission_as_lockstep(plan, chaser):
    (out, contact, sim, _, _, _), (out2, contact2, sim2, order, flew, checks) = lockstep_and_blocks(
        plan, chaser, math.inf)
    assert out2 == out and contact is contact2 is None and sim2 is flew
    assert out[-1].t == plan.duration
    same(sim2.summary(unchecked(0.05, "test")), sim.summary(unchecked(0.05, "test")))
    assert max(checks.blocks) == BLOCK and sum(checks.blocks) == len(out)


def test_a_paced_block_ends_at_its_first_state_a_span_after_its_first(plan, chaser):
    paced: list[float] = []
    out, *_, checks = one_flight(plan, chaser, True, math.inf, math.inf, pace=paced.append, span=0.05)
    # 50 Hz states: 0, 0.02, 0.04, 0.06 (the first 0.05 s or more after 0): four a block
    assert checks.blocks[:-1] == [4] * (len(checks.blocks) - 1) and sum(checks.blocks) == len(out)
    assert paced == [out[min(i + 3, len(out) - 1)].t for i in range(0, len(out), 4)]  # at its last


def test_a_stop_while_a_block_is_computed_ahead_ends_at_its_end_checked_and_published(plan, chaser):
    asked: list[int] = []
    sim = Simulation(plan, chaser)
    out: list[RobotState] = []
    order: list[tuple[str, int]] = []

    def gate(s: RobotState) -> Clearance:
        if s.t >= 2.0 and not asked:
            asked.append(s.seq)  # the cancel comes while the next block is being computed
        return clearance(s, False)

    checks = Checks(gate, order)
    flown = fly_blocks(sim, lambda states, _c: out.extend(states), checks,
                       stopping=lambda: ("cancelled", "by test") if asked else None, size=8)
    summary = flown.sim.summary(unchecked(0.05, "test"))
    assert flown.sim is sim and [seq for what, seq in order if what == "checked"] == [s.seq for s in out]
    # the block with the cancel, then the one computed meanwhile, not more
    assert out[-16].seq <= asked[0] < out[-8].seq
    assert summary.status == "cancelled" and summary.failure.time == out[-1].t == summary.duration
    assert summary.states == len(out) and summary.steps == out[-1].seq


def test_a_late_contact_with_the_gate_open_ends_at_the_last_state_out(plan, chaser):
    """The check fell behind (the gate opened) and then reports a contact of an earlier state:
    nothing more goes out, and the summary ends at the last state that did."""
    sim = Simulation(plan, chaser)
    out: list[RobotState] = []
    relayed: list[Clearance] = []

    class Late:
        def send(self, block):
            self.block = block

        def result(self, block):
            if block[0].t < 2.0:
                return Checked([], None)  # open: no Clearances
            late = clearance(out[3], True)
            return Checked([late], late, [b"late"])

    def publish(states, checked):
        out.extend(states)
        relayed.extend(checked.clearances)

    flown = fly_blocks(sim, publish, Late(), size=16)
    assert flown.contact is not None and flown.contact.seq == out[3].seq and relayed == [flown.contact]
    summary = flown.sim.summary(unchecked(0.05, "test"), flown.contact)
    assert flown.sim is not sim and summary.states == len(out) and summary.steps == out[-1].seq
    assert summary.status == "failed" and summary.failure.reason == "collision"
