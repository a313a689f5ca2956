"""The collision service's core without the bus (services.collision.stream.MissionWatch):
spec and states in any order, one contact report, the end of the stream, a bad target."""

from __future__ import annotations

import pytest

from services.collision import checker_for
from services.collision.stream import GRACE, SPEC_WAIT, MissionWatch
from services.kinematics import Simulation
from services.messages import MissionSpec, RobotState, load_mission
from services.planner import build_plan, initial_base, initial_joints
from services.robot import load_robot

from .conftest import ROOT


@pytest.fixture(scope="module")
def mission() -> tuple[MissionSpec, list[RobotState]]:
    """hit-carrier at a coarser control rate (the same path, fewer steps): contact included."""
    data = load_mission(ROOT / "models" / "missions" / "hit-carrier.yaml").model_dump(exclude_none=True)
    data["control"]["rate_hz"] = 200.0
    data["state_rate_hz"] = 50.0
    spec = MissionSpec.model_validate(data)
    robot = load_robot(spec.robot)
    sim = Simulation(robot, build_plan(spec, robot), spec.control, initial_base(spec),
                     initial_joints(spec, robot), spec.state_rate_hz)
    return spec, list(sim.states())


def test_a_whole_stream(mission):
    spec, states = mission
    w = MissionWatch(spec.id, now=0.0)
    report, early = w.on_spec(spec, 0.0)
    assert report is None and early == []
    out = [w.on_state(s, 1.0) for s in states]
    assert [c.clearance.seq for c in out] == [s.seq for s in states]
    contacts = [c for c in out if c.contact_detail is not None]
    assert len(contacts) == 1  # reported once, at the first state in contact
    (first,) = contacts
    assert first.clearance.in_collision and not out[out.index(first) - 1].clearance.in_collision
    assert first.contact_detail.startswith("end_detector touches carrier/bus at t=")
    assert not w.done(1.0)
    w.on_end(1.0, states=len(states))
    assert w.done(1.0)  # every counted state checked: no need to wait
    # The verdict is what the in-process checker gives for the same states.
    local = checker_for(spec, load_robot(spec.robot))
    for s in states:
        local.check(s)
    assert w.verdict() == local.summary()
    assert first.contact_time == local.summary().first_time


def test_states_before_the_spec_are_held_then_checked_in_order(mission):
    spec, states = mission
    w = MissionWatch(spec.id, now=0.0)
    assert all(w.on_state(s, 0.0) is None for s in states[:30])
    assert not w.done(SPEC_WAIT / 2)
    _, early = w.on_spec(spec, 0.1)
    assert [c.clearance.seq for c in early] == [s.seq for s in states[:30]]
    assert w.checked == 30


def test_states_whose_spec_never_comes_are_dropped_after_a_while(mission):
    _, states = mission
    w = MissionWatch("orphan", now=0.0)
    w.on_state(states[0], 0.0)
    assert not w.done(SPEC_WAIT - 0.1) and w.done(SPEC_WAIT + 0.1)
    assert w.verdict() is None


def test_without_a_state_count_the_end_waits_for_the_stream_to_go_quiet(mission):
    spec, states = mission
    w = MissionWatch(spec.id, now=0.0)
    w.on_spec(spec, 0.0)
    w.on_state(states[0], 5.0)
    w.on_end(5.0)  # a terminal event, no summary
    assert not w.done(5.0 + GRACE / 2)
    w.on_state(states[1], 5.0 + GRACE / 2)  # a late state restarts the wait
    assert not w.done(5.0 + GRACE)
    assert w.done(5.0 + 1.5 * GRACE + 0.1)
    assert w.verdict().states_checked == 2


def test_a_bad_target_is_reported_once_and_nothing_is_checked(mission):
    spec, states = mission
    data = spec.model_dump(exclude_none=True)
    data["target"]["model"] = "hubble"
    w = MissionWatch(spec.id, now=0.0)
    report, _ = w.on_spec(MissionSpec.model_validate(data), 0.0)
    assert report is not None and report.startswith("target.model: unknown target 'hubble'")
    assert w.on_state(states[0], 0.0) is None and w.verdict() is None


def test_a_bad_robot_is_left_to_the_planner_to_report(mission):
    spec, _ = mission
    w = MissionWatch(spec.id, now=0.0)
    report, _ = w.on_spec(MissionSpec.model_validate({**spec.model_dump(exclude_none=True),
                                                      "robot": "hubble"}), 0.0)
    assert report is None and w.error is not None and "unknown robot 'hubble'" in w.error
