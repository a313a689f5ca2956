"""The compiled broad phase (services/collision/sweep.py, native/collision.cpp) against the
exhaustive check, its oracle: on every state of the three presets and on random poses, the
same Clearances (closest pairs, distances and witness points, float for float), the same pairs
below the margin and in contact, and the same verdict. Both run with coal's GJK warm start off
(services/collision/world.py), which makes a distance a function of the pose alone."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from services import native
from services.collision import ClearanceChecker, CollisionWorld, checker_for, sweep
from services.kinematics import Simulation
from services.messages import MissionSpec, Pose, RobotState, load_mission
from services.planner import build_plan
from services.robot import Robot, load_robot
from tests.support.collision import flown
from tests.support.paths import ROOT

MISSIONS = ROOT / "models" / "missions"

def pair_of_checkers(spec: MissionSpec, robot: Robot) -> tuple[ClearanceChecker, ClearanceChecker]:
    exhaustive, broad = checker_for(spec, robot, broad=False), checker_for(spec, robot, broad=True)
    assert exhaustive is not None and broad is not None
    assert exhaustive.sweep is None and broad.sweep is not None
    return exhaustive, broad


def assert_same_check(exhaustive: ClearanceChecker, broad: ClearanceChecker, state: RobotState) -> None:
    ce, cb = exhaustive.check(state), broad.check(state)
    assert cb == ce, f"t={state.t}: {cb} != {ce}"
    de, db = exhaustive.last_distances, broad.last_distances
    assert de is not None and db is not None
    margin = exhaustive.margin
    # The pairs below the margin and in contact: the same, with the same distances.
    below = np.flatnonzero(de < margin)
    assert np.array_equal(np.flatnonzero(db < margin), below)
    assert np.array_equal(db[below], de[below])
    assert np.array_equal(np.flatnonzero(db <= 0.0), np.flatnonzero(de <= 0.0))
    # The others: exact, or a lower bound of a pair neither below the margin nor among the closest.
    bounded = db != de
    assert np.all(db[bounded] < de[bounded])
    assert np.all(de[bounded] > max(margin, ce.closest_pairs[-1].distance))
    # The bounds themselves never above the distance.
    assert np.all(broad.sweep.last_bounds() <= de)


@pytest.mark.parametrize("mission, verdict", [
    ("paper-circle", "safe"), ("too-close", "clearance-violated"), ("hit-carrier", "collision")])
def test_the_presets_give_the_exhaustive_clearances_and_verdict(mission, verdict, paper_run) -> None:
    spec = load_mission(MISSIONS / f"{mission}.yaml")
    robot = load_robot(spec.robot, spec.ee_frame)
    # paper-circle and too-close fly the very same states (test_collision_missions.py).
    states = paper_run.states if mission != "hit-carrier" else flown(spec, robot)
    exhaustive, broad = pair_of_checkers(spec, robot)
    for s in states:
        assert_same_check(exhaustive, broad, s)
    se, sb = exhaustive.summary(), broad.summary()
    assert sb == se and sb.verdict == verdict
    # It did skip pairs: what the broad phase is for (70 pairs; measured ~8 exact per state).
    assert broad.sweep.exact < 0.5 * broad.world.n_pairs * len(states)


@pytest.fixture(scope="module")
def too_close() -> tuple[MissionSpec, Robot, RobotState]:
    spec = load_mission(MISSIONS / "too-close.yaml")
    robot = load_robot(spec.robot, spec.ee_frame)
    sim = Simulation(build_plan(spec, robot), robot)
    return spec, robot, next(iter(sim.states()))


unit = st.floats(-1.0, 1.0, allow_nan=False)
poses = st.tuples(
    st.tuples(st.floats(-0.5, 1.8), st.floats(-1.2, 1.0), st.floats(-1.2, 0.8)),  # about the target
    st.tuples(unit, unit, unit, unit).filter(lambda v: sum(x * x for x in v) > 0.01),
    st.lists(st.floats(-np.pi, np.pi), min_size=6, max_size=6),
)


@settings(max_examples=60, deadline=None)
@given(st.lists(poses, min_size=1, max_size=6))
def test_random_poses_give_the_exhaustive_clearances_and_verdict(too_close, sequence) -> None:
    """Poses anywhere about the target, the arm anywhere: penetrations, self-contact, far."""
    spec, robot, template = too_close
    exhaustive, broad = pair_of_checkers(spec, robot)
    for i, (position, quaternion, q) in enumerate(sequence):
        quat = np.asarray(quaternion) / np.linalg.norm(quaternion)
        state = template.model_copy(update={
            "seq": i, "t": 0.01 * i, "q": q,
            "base": Pose(position=list(position), quaternion=quat.tolist())})
        assert_same_check(exhaustive, broad, state)
    assert broad.summary() == exhaustive.summary()


def random_state(template: RobotState, rng: np.random.Generator, i: int) -> RobotState:
    v = rng.normal(size=4)
    return template.model_copy(update={
        "seq": i, "t": 0.01 * i, "q": rng.uniform(-np.pi, np.pi, 6).tolist(),
        "base": Pose(position=rng.uniform([-0.5, -1.2, -1.2], [1.8, 1.0, 0.8]).tolist(),
                     quaternion=(v / np.linalg.norm(v)).tolist())})


def test_a_first_crossing_from_a_pair_left_at_its_bound(too_close) -> None:
    """A state clear of the margin, then one below it through a pair the broad phase had only
    bounded at the first: the crossing time interpolates from that pair's exact distance
    there, as the exhaustive check does (without the checker's recomputation it did not)."""
    spec, robot, template = too_close
    rng = np.random.default_rng(3)
    found = 0
    for _ in range(400):
        exhaustive, broad = pair_of_checkers(spec, robot)
        first = random_state(template, rng, 0)
        assert_same_check(exhaustive, broad, first)
        if (exhaustive.last_distances < spec.safety_clearance).any():
            continue
        bounded = broad.last_distances != exhaustive.last_distances
        assert_same_check(exhaustive, broad, random_state(template, rng, 1))
        crossed = exhaustive.last_distances < spec.safety_clearance
        assert broad.summary() == exhaustive.summary()
        found += bool((crossed & bounded).any())
        if found == 5:
            break
    assert found == 5


def test_a_distance_is_a_function_of_the_pose_alone(too_close) -> None:
    """What the equality rests on: with the warm start off, a pair's distance does not depend
    on the poses computed before (with Pinocchio's default it did, by up to 3.7e-6 m)."""
    spec, robot, _ = too_close
    rng = np.random.default_rng(7)
    qs = [np.array([*rng.uniform(-0.5, 1.5, 3), *(v := rng.normal(size=4)) / np.linalg.norm(v),
                    *rng.uniform(-np.pi, np.pi, 6)]) for _ in range(40)]
    fresh = [CollisionWorld(robot, spec.target).distances(q) for q in qs]
    one = CollisionWorld(robot, spec.target)
    for i in np.random.default_rng(8).permutation(len(qs)):
        assert np.array_equal(one.distances(qs[i]), fresh[i])


def test_the_broad_phase_refuses_a_warm_started_workspace(too_close) -> None:
    import pinocchio as pin

    spec, robot, _ = too_close
    world = CollisionWorld(robot, spec.target)
    with pytest.raises(ValueError, match="warm-starts GJK"):
        native.PairSweep(robot.model, world.geometry, pin.GeometryData(world.geometry), 0.05, 5)
    broad = sweep.Sweep(world, 0.05, 5)
    with pytest.raises(ValueError, match="q has 3 values"):
        broad.check(np.zeros(3))


def test_without_the_compiled_core_the_check_is_exhaustive(too_close, monkeypatch) -> None:
    spec, robot, state = too_close
    monkeypatch.setenv("FLYALONG_CORE", "python")
    checker = checker_for(spec, robot)
    assert checker is not None and checker.sweep is None
    monkeypatch.delenv("FLYALONG_CORE")
    native = checker_for(spec, robot)
    assert native is not None and native.sweep is not None
    assert native.check(state) == checker.check(state)
