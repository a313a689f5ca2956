"""The collision service's core without the bus (services.collision.stream.MissionWatch):
plan and states in any order, the verdict query, the end of the stream, what cannot be checked."""

from __future__ import annotations

import pytest

from services.collision import checker_for
from services.collision.checker import configuration_of
from services.collision.stream import ANSWER_WAIT, GRACE, PLAN_WAIT, PROGRESS_EVERY, MissionWatch
from services.kinematics import Simulation
from services.messages import MissionSpec, Plan, RobotState, load_mission
from services.planner import build_plan
from services.robot import load_robot
from tests.support.paths import ROOT


@pytest.fixture(scope="module")
def mission() -> tuple[Plan, list[RobotState]]:
    """hit-carrier at a coarser control rate (the same path, fewer steps): contact included."""
    data = load_mission(ROOT / "models" / "missions" / "hit-carrier.yaml").model_dump(exclude_none=True)
    data["control"]["rate_hz"] = 200.0
    data["state_rate_hz"] = 50.0
    spec = MissionSpec.model_validate(data)
    robot = load_robot(spec.robot)
    plan = build_plan(spec, robot)
    sim = Simulation(plan, robot)
    return plan, list(sim.states())


def test_a_whole_stream_and_the_verdict_query(mission):
    plan, states = mission
    w = MissionWatch(plan.mission_id, now=0.0)
    early, held = w.on_plan(plan, 0.0)
    assert early is None and held == []
    out = [w.on_state(configuration_of(s), 1.0) for s in states]
    assert [c.seq for c in out] == [s.seq for s in states]
    first = next(c for c in out if c.in_collision)
    assert not out[out.index(first) - 1].in_collision
    assert not w.answerable(1.0) and not w.done(1.0)  # nobody asked, nobody ended it
    w.on_query(len(states), 1.0)
    assert w.answerable(1.0)  # every state flown is checked: answered at once
    # The verdict is what the in-process checker gives for the same states.
    local = checker_for(plan, load_robot(plan.robot))
    for s in states:
        local.check(s)
    assert w.verdict() == local.summary()
    assert w.verdict().verdict == "collision" and w.verdict().first_time <= first.t


def test_a_query_waits_for_states_still_on_their_way(mission):
    plan, states = mission
    w = MissionWatch(plan.mission_id, now=0.0)
    w.on_plan(plan, 0.0)
    for s in states[:10]:
        w.on_state(configuration_of(s), 0.0)
    w.on_query(12, 0.0)
    assert not w.answerable(0.1)
    w.on_state(configuration_of(states[10]), 0.1)
    w.on_state(configuration_of(states[11]), 0.1)
    assert w.answerable(0.1) and w.verdict().states_checked == 12
    w2 = MissionWatch(plan.mission_id, now=0.0)
    w2.on_plan(plan, 0.0)
    w2.on_state(configuration_of(states[0]), 0.0)
    w2.on_query(5, 0.0)  # four never come: answered after the wait, with what was checked
    assert not w2.answerable(ANSWER_WAIT - 0.1) and w2.answerable(ANSWER_WAIT + 0.1)
    assert w2.verdict().states_checked == 1


def test_states_before_the_plan_are_held_then_checked_in_order(mission):
    plan, states = mission
    w = MissionWatch(plan.mission_id, now=0.0)
    assert all(w.on_state(configuration_of(s), 0.0) is None for s in states[:30])
    assert not w.done(PLAN_WAIT / 2)
    _, held = w.on_plan(plan, 0.1)
    assert [c.seq for c in held] == [s.seq for s in states[:30]]
    assert w.checked == 30


def test_states_whose_plan_never_comes_are_dropped_after_a_while(mission):
    _, states = mission
    w = MissionWatch("orphan", now=0.0)
    w.on_state(configuration_of(states[0]), 0.0)
    assert not w.done(PLAN_WAIT - 0.1) and w.done(PLAN_WAIT + 0.1)
    v = w.verdict()
    assert v.verdict == "unchecked" and v.states_checked == 0 and "plan" in v.detail


def test_ended_by_another_service_the_watch_waits_for_the_stream_to_go_quiet(mission):
    plan, states = mission
    w = MissionWatch(plan.mission_id, now=0.0)
    w.on_plan(plan, 0.0)
    w.on_state(configuration_of(states[0]), 5.0)
    w.on_end(5.0)  # e.g. the monitor's service-lost: nobody will ask
    assert not w.done(5.0 + GRACE / 2)
    w.on_state(configuration_of(states[1]), 5.0 + GRACE / 2)  # a late state restarts the wait
    assert not w.done(5.0 + GRACE)
    assert w.done(5.0 + 1.5 * GRACE + 0.1)
    assert w.verdict().states_checked == 2


def test_a_world_that_cannot_be_built_is_announced_unchecked_at_once(mission):
    plan, states = mission
    bad = plan.model_copy(update={"target": plan.target.model_copy(update={"model": "hubble"})})
    w = MissionWatch(plan.mission_id, now=0.0)
    early, _ = w.on_plan(bad, 0.0)
    assert early is not None and early.verdict == "unchecked"
    assert "target.model: unknown target 'hubble'" in early.detail
    assert w.on_state(configuration_of(states[0]), 0.0) is None and w.verdict() == early


def test_a_bad_robot_is_left_to_the_planner_to_report(mission):
    plan, _ = mission
    w = MissionWatch(plan.mission_id, now=0.0)
    early, _ = w.on_plan(plan.model_copy(update={"robot": "hubble"}), 0.0)
    assert early is None and w.error is not None and "unknown robot 'hubble'" in w.error


def test_a_word_of_progress_only_while_behind_and_not_clearing_the_mission(mission):
    """CheckProgress (the gate waits as long as it hears from us) is due for a mission still
    flying, while messages wait in the inbox, once a PROGRESS_EVERY without its Clearances; an
    idle checker says nothing (silence then means the block never came)."""
    plan, states = mission
    w = MissionWatch(plan.mission_id, now=0.0)
    assert not w.progress_due(5.0, backlog=10)  # no plan: nothing to work on
    w.on_plan(plan, 0.0)
    assert not w.progress_due(0.5, backlog=10)  # heard of (the plan) within the second
    assert w.progress_due(PROGRESS_EVERY, backlog=10)
    assert not w.progress_due(PROGRESS_EVERY + 0.5, backlog=10)  # once a second
    assert not w.progress_due(10.0, backlog=0)  # not behind: no word
    w.on_states([configuration_of(states[0])], 10.0)  # its Clearances went out: they say it
    assert not w.progress_due(10.5, backlog=10) and w.progress_due(11.0, backlog=10)
    w.on_end(12.0)
    assert not w.progress_due(20.0, backlog=10)  # ended: nobody waits for it
