"""The planner: the paper's circle (eq. 12-13), the approach, lines, joint paths, errors."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from services.messages import MissionError, MissionSpec
from services.planner import CompiledPlan, PlanningError, build_plan


@pytest.fixture(scope="module")
def paper_plan(paper_spec, chaser):
    return build_plan(paper_spec, chaser)


def test_paper_plan_segments(paper_plan):
    kinds = [(s.type, s.label) for s in paper_plan.segments]
    assert kinds == [("line", "approach"), ("circle", "circle"), ("hold", "hold")]
    assert paper_plan.duration == pytest.approx(85.0)
    assert paper_plan.start_pose.position == pytest.approx([2.18, -0.15, 0.88], abs=2e-4)


def test_circle_follows_eq12(paper_plan, paper_spec):
    """p_e = T_c [r cos θc, r sin θc, 0, 1]ᵀ: on the circle, in T_c's x-y plane."""
    seg = paper_spec.trajectory[1]
    centre = np.array(seg.frame.position)
    tc = seg.frame.matrix()
    ref = CompiledPlan(paper_plan)
    circle = paper_plan.segments[1]
    for t in np.linspace(circle.t0, circle.t0 + circle.duration, 97):
        r = ref.at(float(t))
        local = tc.T @ (r.position - centre)
        assert math.hypot(local[0], local[1]) == pytest.approx(0.35, abs=1e-12)
        assert local[2] == pytest.approx(0.0, abs=1e-12)
        # The probe's orientation is held over the circle.
        assert np.allclose(r.rotation, ref.at(circle.t0).rotation, atol=1e-15)


def test_circle_starts_at_theta_zero_and_closes(paper_plan, paper_spec):
    seg = paper_spec.trajectory[1]
    start = np.array(seg.frame.position) + seg.frame.matrix() @ [0.35, 0, 0]
    ref = CompiledPlan(paper_plan)
    c = paper_plan.segments[1]
    assert np.allclose(ref.at(c.t0).position, start, atol=1e-15)
    assert np.allclose(ref.at(c.t0 + c.duration).position, start, atol=1e-12)
    mid = ref.at(c.t0 + c.duration / 2).position  # θc = π: the opposite point
    assert np.linalg.norm(mid - start) == pytest.approx(0.7, abs=1e-12)


def test_approach_is_smooth_and_lands_on_the_circle(paper_plan):
    ref = CompiledPlan(paper_plan)
    a, c = paper_plan.segments[0], paper_plan.segments[1]
    assert np.allclose(ref.at(a.t0).velocity, 0.0) and np.allclose(ref.at(c.t0).velocity, 0.0)
    assert np.allclose(ref.at(a.t0 + a.duration).position, ref.at(c.t0).position, atol=1e-15)


@pytest.mark.parametrize("seconds", [1.0, 10.0, 19.9, 25.0, 50.0, 79.0])
def test_reference_twist_is_the_derivative_of_the_pose(paper_plan, seconds):
    ref = CompiledPlan(paper_plan)
    h = 1e-6
    a, b, r = ref.at(seconds - h), ref.at(seconds + h), ref.at(seconds)
    assert np.allclose(r.velocity, (b.position - a.position) / (2 * h), atol=1e-8)


def test_line_with_rotation(chaser, paper_spec):
    spec = _with_trajectory(paper_spec, [
        {"type": "line", "to": {"position": [2.0, -0.1, 0.8], "rpy": [-3.0, -0.4, -2.9]},
         "duration": 5.0},
        {"type": "hold", "duration": 1.0}])
    plan = build_plan(spec, chaser)
    ref = CompiledPlan(plan)
    end = ref.at(5.0)
    assert np.allclose(end.position, [2.0, -0.1, 0.8], atol=1e-15)
    target = spec.trajectory[0].to.matrix()
    assert np.allclose(end.rotation, target, atol=1e-12)
    h = 1e-6
    r0, r1 = ref.at(2.5 - h).rotation, ref.at(2.5 + h).rotation
    import pinocchio as pin

    w_fd = pin.log3(r1 @ r0.T) / (2 * h)
    assert np.allclose(ref.at(2.5).angular_velocity, w_fd, atol=1e-7)


def test_joint_path_passes_its_waypoints(chaser, paper_spec):
    spec = _with_trajectory(paper_spec, [
        {"type": "joints", "unit": "deg", "duration": 2.0,
         "waypoints": [[170, -45, -115, 5, 235, 0], [175, -40, -120, 0, 240, 5]]},
        {"type": "hold", "duration": 1.0}])
    plan = build_plan(spec, chaser)
    ref = CompiledPlan(plan)
    assert np.allclose(np.degrees(ref.at(2.0).joints), [170, -45, -115, 5, 235, 0])
    assert np.allclose(np.degrees(ref.at(4.0).joints), [175, -40, -120, 0, 240, 5])
    assert np.allclose(ref.at(5.0).joints, ref.at(4.0).joints)  # the hold keeps the joints


def _with_trajectory(spec: MissionSpec, trajectory: list[dict]) -> MissionSpec:
    data = spec.model_dump(exclude_none=True)
    data["trajectory"] = trajectory
    return MissionSpec.model_validate(data)


def test_circle_without_approach_is_refused(chaser, paper_spec):
    spec = _with_trajectory(paper_spec, [paper_spec.model_dump(exclude_none=True)["trajectory"][1]])
    with pytest.raises(PlanningError, match=r"trajectory\[0\] \(circle\): the circle starts 1.0\d+ m "
                       "from where the probe is; put an approach segment before it"):
        build_plan(spec, chaser)


def test_unreachable_circle(chaser, paper_spec):
    data = paper_spec.model_dump(exclude_none=True)
    data["trajectory"][1]["frame"]["position"] = [4.5, -0.135, -0.135]
    with pytest.raises(PlanningError, match="beyond its reach") as err:
        build_plan(MissionSpec.model_validate(data), chaser)
    assert err.value.reason == "unreachable"


def test_wrong_joint_count(chaser, paper_spec):
    data = paper_spec.model_dump(exclude_none=True)
    data["initial"]["joints_deg"] = [0, 0, 0]
    with pytest.raises(MissionError, match=r"initial.joints_deg: robot 'chaser' has 6 joints"):
        build_plan(MissionSpec.model_validate(data), chaser)


def test_initial_joints_outside_limits(chaser, paper_spec):
    data = paper_spec.model_dump(exclude_none=True)
    data["initial"]["joints_deg"][2] = 175.0
    with pytest.raises(MissionError, match=r"initial.joints_deg\[2\]: 175.00 deg is outside"):
        build_plan(MissionSpec.model_validate(data), chaser)


@given(radius=st.floats(0.05, 0.4), turns=st.floats(0.25, 2.0), cw=st.booleans(),
       duration=st.floats(5.0, 100.0))
@settings(max_examples=25, deadline=None)
def test_random_circles_close_after_whole_turns(chaser, paper_spec, radius, turns, cw, duration):
    data = paper_spec.model_dump(exclude_none=True)
    data["trajectory"][1].update(radius=radius, turns=turns, duration=duration,
                                 direction="cw" if cw else "ccw")
    plan = build_plan(MissionSpec.model_validate(data), chaser)
    ref = CompiledPlan(plan)
    c = plan.segments[1]
    start, end = ref.at(c.t0).position, ref.at(c.t0 + duration).position
    angle = 2 * math.pi * turns
    assert np.linalg.norm(end - start) == pytest.approx(2 * radius * abs(math.sin(angle / 2)),
                                                        abs=1e-10)
    # Direction: ccw turns positively about the frame's z axis (seen in the frame at the start).
    rc = CompiledPlan(plan).parts[1].e2  # r·y axis of T_c
    v0 = ref.at(c.t0 + 0.01 * duration).velocity
    assert (v0 @ rc > 0) == (not cw)


def test_the_work_a_mission_asks_for_is_bounded(paper_spec):
    from services.planner import plan_mission
    from services.planner.limits import Limits

    long = MissionSpec.model_validate({**paper_spec.model_dump(exclude_none=True),
                                       "trajectory": [{"type": "joints", "duration": 1e6,
                                                       "waypoints": [[3.0, -0.7, -2.0, 0.0, 4.1, 0.1]]}]})
    with pytest.raises(MissionError, match=r"trajectory: 1,000,000,000 control steps .* more than the "
                                           r"limit of 20,000,000 \(FLYALONG_MAX_STEPS\)"):
        plan_mission(long)  # refused before the joint path is integrated (it would take hours)
    with pytest.raises(MissionError, match=r"state_rate_hz: 8,500 states .* limit of 1,000"):
        plan_mission(paper_spec, Limits(max_states=1000))
    assert Limits.from_env({"FLYALONG_MAX_STEPS": "5"}).max_steps == 5
    with pytest.raises(ValueError, match="FLYALONG_MAX_STEPS"):
        Limits.from_env({"FLYALONG_MAX_STEPS": "lots"})
