"""The verdict of whole missions through the in-process pipeline (`flyalong simulate`'s path):
the paper mission, the two presets that go wrong, and a fine search that checks each first
time against the same mission streamed at every control step."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from matplotlib.image import imread

from services.collision import checker_for
from services.kinematics import Simulation
from services.messages import Clearance, CollisionSummary, MissionSpec, load_mission
from services.planner import build_plan
from services.robot import load_robot
from services.simulate import MissionResult, run_mission
from services.simulate.plots import write_plots
from tests.support.paths import ROOT

MISSIONS = ROOT / "models" / "missions"


def run_with_clearances(spec: MissionSpec) -> tuple[MissionResult, list[Clearance]]:
    seen: list[Clearance] = []
    result = run_mission(spec, observers=[lambda topic, m: seen.append(m) if topic == "clearance" else None])
    return result, seen


@pytest.fixture(scope="module")
def hit_carrier() -> tuple[MissionResult, list[Clearance]]:
    return run_with_clearances(load_mission(MISSIONS / "hit-carrier.yaml"))


@pytest.fixture(scope="module")
def too_close(paper_run) -> tuple[CollisionSummary, list[Clearance]]:
    """too-close is the paper mission with the target 4 cm closer: the same robot, start,
    trajectory and control, so it flies the very same states (the kinematics knows nothing of
    the target). Its verdict is the collision checker's, as the pipeline runs it, over the
    paper run's states: the 85 s are not flown twice."""
    spec = load_mission(MISSIONS / "too-close.yaml")
    same = {"id", "description", "target"}
    assert spec.model_dump(exclude=same) == paper_run.spec.model_dump(exclude=same)
    assert spec.target != paper_run.spec.target
    checker = checker_for(spec, load_robot(spec.robot, spec.ee_frame))
    clearances = [checker.check(s) for s in paper_run.states]
    return checker.summary(), clearances


def fine_search(spec: MissionSpec, level: float, strict: bool) -> tuple[float, tuple[str, str], float]:
    """The first state, streaming at every control step, at which any pair's distance is at
    or below `level` (below, if strict): (its time, the pair, the control step)."""
    robot = load_robot(spec.robot, spec.ee_frame)
    plan = build_plan(spec, robot)
    sim = Simulation(plan.model_copy(update={"state_rate_hz": spec.control.rate_hz}), robot)
    world = checker_for(spec, robot).world
    for s in sim.states():  # stops at the first crossing: no need to simulate the rest
        d = world.distances(np.array([*s.base.position, *s.base.quaternion, *s.q]))
        past = d < level if strict else d <= level
        if past.any():
            return s.t, world.names[int(np.argmin(np.where(past, d, np.inf)))], 1.0 / spec.control.rate_hz
    raise AssertionError("the fine search found no crossing")


def test_hit_carrier_is_a_collision_of_the_detector_with_the_bus(hit_carrier):
    result, clearances = hit_carrier
    s, c = result.summary, result.summary.collision
    assert (s.status, s.verdict, c.verdict) == ("failed", "collision", "collision")
    assert s.failure.reason == "collision" and s.failure.time == c.first_time
    assert s.failure.detail == f"end_detector touches carrier/bus at t={c.first_time:.3f} s"
    assert c.first_pair == ("end_detector", "carrier/bus")
    assert c.first_time == pytest.approx(8.40, abs=0.05)
    assert c.states_checked == len(clearances) == s.states
    # The mission stops at the first state in contact: the last one, and nothing after it.
    first = next(x for x in clearances if x.in_collision)
    assert first is clearances[-1] and s.duration == first.t
    assert c.min_distance == first.min_distance < 0
    before = clearances[clearances.index(first) - 1]
    assert before.t < c.first_time <= first.t and not before.in_collision
    assert (first.closest.a, first.closest.b) == c.first_pair and first.closest.distance < 0


@pytest.mark.slow  # the oracle: the mission again, a state at every control step
def test_hit_carrier_first_contact_is_within_a_control_step_of_the_fine_search(hit_carrier):
    spec = load_mission(MISSIONS / "hit-carrier.yaml")
    c = hit_carrier[0].summary.collision
    t_fine, pair, dt = fine_search(spec, 0.0, strict=False)
    assert pair == c.first_pair
    assert abs(c.first_time - t_fine) <= dt, (c.first_time, t_fine)
    # ... and much closer than the state interval (10 ms) a state-by-state answer would give.
    assert spec.state_rate_hz * dt < 1


def test_too_close_violates_the_margin_but_touches_nothing(too_close):
    c, clearances = too_close
    assert c.verdict == "clearance-violated" and c.safety_clearance == 0.05
    assert c.first_pair == c.min_pair == ("end_detector", "target/bus")
    # The face is 6 cm below the circle's plane instead of 10: the detector's end passes
    # about 3 cm from it (the paper mission's 71.4 mm less 4 cm).
    assert c.min_distance == pytest.approx(0.0714 - 0.04, abs=2e-3)
    assert not any(x.in_collision for x in clearances)
    # No other pair ever comes within the margin.
    for x in clearances:
        for p in x.closest_pairs:
            if p.distance < c.safety_clearance:
                assert (p.a, p.b) == ("end_detector", "target/bus"), (x.t, p)


@pytest.mark.slow  # the oracle: the mission again, a state at every control step
def test_too_close_first_violation_is_within_a_control_step_of_the_fine_search(too_close):
    spec = load_mission(MISSIONS / "too-close.yaml")
    c = too_close[0]
    t_fine, pair, dt = fine_search(spec, spec.safety_clearance, strict=True)
    assert pair == c.first_pair
    assert abs(c.first_time - t_fine) <= dt, (c.first_time, t_fine)


def test_a_mission_that_keeps_its_distance_is_safe():
    """The paper's initial pose, held: every pair stays clear of the margin."""
    data = load_mission(MISSIONS / "paper-circle.yaml").model_dump(exclude_none=True)
    data.update(id="ready-hold", trajectory=[{"type": "hold", "duration": 1.0}])
    result, clearances = run_with_clearances(MissionSpec.model_validate(data))
    c = result.summary.collision
    assert c.verdict == "safe" and c.first_time is None and c.first_pair is None
    assert c.min_distance == pytest.approx(min(x.min_distance for x in clearances))
    assert c.min_distance > 0.05
    assert all(not x.below_margin for x in clearances)


def test_the_paper_mission_gets_a_verdict(paper_run):
    c = paper_run.summary.collision
    assert c is not None and c.pairs_checked == 70 and c.states_checked == paper_run.summary.states
    assert c.min_distance == pytest.approx(min(paper_run.trace.clearance))


def test_the_paper_mission_is_safe(paper_run):
    c = paper_run.summary.collision  # (a local: the whole run in an assert message is slow)
    assert c.verdict == "safe" and c.first_time is None
    # Its closest approach: the detector over the target's face, 71.4 mm.
    assert c.min_pair == ("end_detector", "target/bus")
    assert c.min_distance == pytest.approx(0.0714, abs=1e-3)


def test_clearance_plot_is_written_with_the_others(hit_carrier, tmp_path: Path):
    result, _ = hit_carrier
    paths = write_plots(result.trace, result.plan, result.summary, tmp_path)
    assert [p.name for p in paths][-1] == "clearance.png"
    data = (tmp_path / "clearance.png").read_bytes()
    assert data.startswith(b"\x89PNG\r\n\x1a\n") and len(data) > 10_000
    image = imread(tmp_path / "clearance.png")
    assert image.ndim == 3 and min(image.shape[:2]) > 300
    # The contact band is drawn (the mission stops at first contact, just inside it).
    pink = np.all(np.abs(image[..., :3] - np.array([0xF4, 0xC7, 0xC3]) / 255) < 0.02, axis=-1)
    assert pink.mean() > 0.02
