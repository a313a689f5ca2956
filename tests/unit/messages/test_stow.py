"""services/messages/segments/stow.py: the stow's reference (rest to rest from its start to the
SRDF's stowed joints, its start given at the segment's first step when the planner does not know
it), its planning (the start where the planner knows it, what may follow it) and its errors."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest
from pydantic import ValidationError

from services.messages import MissionSpec, PlannedStow, StowSegment
from services.messages.segments import KINDS, PlanningError
from services.messages.segments.stow import StowPart, peak_rate_factor
from services.planner import CompiledPlan, build_plan
from services.robot import load_robot
from tests.support.missions import PAPER_JOINTS_DEG, short_paper
from tests.support.paths import ROOT

START = np.radians(PAPER_JOINTS_DEG)


def planned(profile: str = "quintic", start: np.ndarray | None = START, goal=None) -> PlannedStow:
    goal = np.radians([180, -160, -55, 0, 270, 0]) if goal is None else goal
    return PlannedStow(type="stow", t0=0.0, duration=10.0, goal=list(goal),
                       start=None if start is None else list(start), profile=profile, blend=0.25)


@pytest.mark.parametrize("profile", ["quintic", "trapezoid"])
def test_the_reference_runs_rest_to_rest_from_the_start_to_the_stowed_joints(profile):
    seg = planned(profile)
    part = StowPart(seg)
    assert not part.takes_joints
    goal = np.array(seg.goal)
    _, _, q0 = part.target(0.0)
    _, _, q1 = part.target(seg.duration)
    assert np.array_equal(q0, START) and np.array_equal(q1, goal)  # exactly, not nearly
    for t in (0.0, seg.duration):  # at rest at both ends: rate and acceleration zero
        assert np.array_equal(part.rates(t)[2], np.zeros(6))
        h = 1e-4
        a = (part.rates(min(t + h, seg.duration))[2] - part.rates(max(t - h, 0.0))[2]) / h
        assert np.abs(a).max() < 1e-2
    for t in np.linspace(0.3, 9.7, 11):  # the rates are the derivative of the joints
        h = 1e-6
        fd = (part.target(t + h)[2] - part.target(t - h)[2]) / (2 * h)
        np.testing.assert_allclose(part.rates(t)[2], fd, atol=1e-7)
        # on the straight joint-space segment between start and goal
        moves = goal != START
        s = (part.target(t)[2] - START)[moves] / (goal - START)[moves]
        assert np.ptp(s) < 1e-12 and 0.0 < s[0] < 1.0
        assert np.array_equal(part.target(t)[2][~moves], START[~moves])
    # The peak rate is the profile's factor times the distance over the time.
    peak = max(np.abs(part.rates(t)[2]).max() for t in np.linspace(0, 10, 2001))
    expected = peak_rate_factor(profile, 0.25) * np.abs(goal - START).max() / 10.0
    assert peak == pytest.approx(expected, rel=1e-5)


def test_a_part_without_its_start_takes_the_joints_it_is_given():
    part = StowPart(planned(start=None))
    assert part.takes_joints
    assert np.isnan(part.target(1.0)[2]).all()  # nothing to run from yet
    joints = START + 0.01
    part.begin(joints)
    joints[:] = 0.0  # begin() keeps its own copy
    np.testing.assert_array_equal(part.target(0.0)[2], START + 0.01)
    np.testing.assert_array_equal(part.target(10.0)[2], planned().goal)
    assert part.arrays()["start"] is None  # what the compiled loop reads: the plan's start
    assert part.arrays()["kind"] == "stow"


def _spec(trajectory: list[dict], robot: str = "chaser", rate_hz: float = 100.0,
          joints_deg=PAPER_JOINTS_DEG) -> MissionSpec:
    return MissionSpec.model_validate({
        "id": "stow", "robot": robot, "initial": {"joints_deg": list(joints_deg)},
        "trajectory": trajectory, "control": {"rate_hz": rate_hz}, "state_rate_hz": 50})


def test_a_stow_first_starts_from_the_initial_joints_and_the_planner_follows_it(chaser):
    spec = _spec([{"type": "stow", "duration": 18.0}, {"type": "hold", "duration": 1.0},
                  {"type": "joints", "duration": 2.0, "unit": "deg",
                   "waypoints": [[180, -160, -50, 0, 270, 0]]}, {"type": "stow", "duration": 2.0}])
    plan = build_plan(spec, chaser)
    stow, hold, joints, again = plan.segments
    assert stow.type == "stow" and stow.start == pytest.approx(START.tolist(), abs=0)
    assert stow.goal == chaser.stowed.tolist() and stow.label == "stow"
    assert hold.joints == chaser.stowed.tolist()  # the hold holds the stowed joints
    assert joints.waypoints[0] == chaser.stowed.tolist()
    assert again.start == joints.waypoints[-1]  # known after a joint path too
    ref = CompiledPlan(plan)
    assert ref.start_steps(100.0, 2300) == []  # nothing to take in flight
    np.testing.assert_array_equal(ref.at(18.0).joints, chaser.stowed)


def test_a_stow_after_a_circle_takes_its_start_in_flight(chaser, paper_spec):
    data = short_paper(paper_spec).model_dump(exclude_none=True)
    data["trajectory"][2:] = [{"type": "stow", "duration": 20.0}, {"type": "hold", "duration": 1},
                              {"type": "stow", "duration": 1.0}]
    plan = build_plan(MissionSpec.model_validate(data), chaser)
    stow, hold, again = plan.segments[2:]
    assert stow.start is None and stow.t0 == 24.0
    assert hold.joints == chaser.stowed.tolist() and again.start == chaser.stowed.tolist()
    assert CompiledPlan(plan).start_steps(500.0, round(plan.duration * 500)) == [(12000, 2)]


@pytest.mark.parametrize("after", [
    {"type": "line", "duration": 1.0, "to": {"position": [1.0, 0.0, 1.0]}},
    {"type": "approach", "duration": 1.0}])
def test_after_a_stow_that_follows_a_cartesian_segment_no_pose_is_planned_from(chaser, paper_spec,
                                                                              after):
    data = short_paper(paper_spec).model_dump(exclude_none=True)
    circle = data["trajectory"][1]
    data["trajectory"][2:] = [{"type": "stow", "duration": 20.0}, {"type": "hold", "duration": 1},
                              after, circle]
    with pytest.raises(PlanningError, match=re.escape(
            f"trajectory[4] ({after['type']}): the probe's pose is not known here: the stow "
            "before it follows a Cartesian segment")) as err:
        build_plan(MissionSpec.model_validate(data), chaser)
    assert err.value.reason == "invalid" and "only joints, hold and stow segments" in str(err.value)


def test_a_stow_too_fast_for_the_rate_limits_is_refused_at_planning(chaser):
    with pytest.raises(PlanningError, match=re.escape(
            "trajectory[0] (stow): joint2 would need 0.3927 rad/s, over its velocity limit of "
            "0.35 rad/s: 1.12 times too fast (a duration of at least 11.22 s)")) as err:
        build_plan(_spec([{"type": "stow", "duration": 10.0}]), chaser)
    assert err.value.reason == "rate-limit"
    # The trapezoid's lower peak (1 / (1 − blend) instead of 1.875) flies in the same time.
    build_plan(_spec([{"type": "stow", "duration": 10.0, "profile": "trapezoid",
                       "blend": 0.3}]), chaser)


def _copy_with_srdf(tmp_path: Path, srdf: str | None) -> Path:
    urdf = tmp_path / "nostow.urdf"
    urdf.write_text((ROOT / "models" / "chaser" / "chaser.urdf").read_text())
    if srdf is not None:
        urdf.with_suffix(".srdf").write_text(srdf)
    return urdf


def test_a_robot_without_a_stowed_state_cannot_stow(tmp_path: Path):
    urdf = _copy_with_srdf(tmp_path, None)
    spec = _spec([{"type": "hold", "duration": 1.0}, {"type": "stow", "duration": 20.0}],
                 robot=str(urdf))
    with pytest.raises(PlanningError, match=re.escape(
            f"trajectory[1] (stow): robot '{urdf}' has no SRDF group_state 'stowed'")) as err:
        build_plan(spec, load_robot(urdf))
    assert err.value.reason == "invalid"


def test_a_stowed_state_outside_the_joint_limits_cannot_be_flown_to(tmp_path: Path):
    joints = "".join(f'<joint name="joint{j}" value="{v}"/>'
                     for j, v in zip(range(1, 7), [0, 0, 3.0, 0, 0, 0], strict=True))
    urdf = _copy_with_srdf(tmp_path, f'<robot><group_state name="stowed" group="arm">{joints}'
                                     "</group_state></robot>")
    spec = _spec([{"type": "stow", "duration": 30.0}], robot=str(urdf))
    with pytest.raises(PlanningError, match=re.escape(
            "trajectory[0] (stow): the SRDF group_state 'stowed' puts joint3 at 171.887 deg, "
            "outside its limits [-170.0, 170.0] deg")):
        build_plan(spec, load_robot(urdf))


def test_the_duration_is_snapped_to_the_control_grid_and_bounded(chaser):
    spec = _spec([{"type": "stow", "duration": 20.0033}], rate_hz=100.0)
    (stow,) = build_plan(spec, chaser).segments
    assert stow.duration == pytest.approx(20.0, abs=1e-12)
    assert KINDS["stow"].bound(spec.trajectory[0]) == pytest.approx(20.0033)


@pytest.mark.parametrize("bad, says", [
    ({"duration": 0}, "greater than 0"), ({"duration": math.inf}, "finite number"),
    ({"duration": 5, "profile": "cubic"}, "'quintic' or 'trapezoid'"),
    ({"duration": 5, "blend": 0.7}, "less than or equal to 0.5"),
    ({"duration": 5, "goal": [0, 0, 0, 0, 0, 0]}, "Extra inputs are not permitted"),
    ({}, "Field required")])
def test_a_bad_stow_segment_is_refused_naming_its_field(bad, says):
    with pytest.raises(ValidationError, match=says):
        StowSegment.model_validate({"type": "stow", **bad})
