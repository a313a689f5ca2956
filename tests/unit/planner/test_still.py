"""The drift-minimising approach (services.planner.still, `minimise: base-rotation`): its
gradients against finite differences, its integrator's order, and what the flight makes of it
(the base rotation over the approach from the flown states, the landing on the circle, the
limits and the clearance), against the straight-line approach flown the same way."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from services.collision import checker_for
from services.floating import FreeFloating, start_configuration, start_state
from services.geometry import quaternion_to_matrix, rotation_angle
from services.kinematics import Simulation
from services.messages import MissionFileError, MissionSpec, RobotState, load_mission, parse_mission
from services.planner import CompiledPlan, PlanningError, build_plan, still
from services.planner.segments import circle_start
from services.simulate import run_mission

STILL = Path(__file__).resolve().parents[3] / "models" / "missions" / "paper-circle-still.yaml"
APPROACH = 20.0  # s, the preset's approach


@pytest.fixture(scope="module")
def still_spec() -> MissionSpec:
    return load_mission(STILL)


def shortened(spec: MissionSpec, minimise: bool = True) -> MissionSpec:
    """The preset with its 20 s approach kept (the drift it can cancel depends on the time the
    rate limits give it) but a 16 s circle, a 0.5 s hold and 500 Hz control."""
    data = spec.model_dump(exclude_none=True)
    data["id"] = "still-short"
    if not minimise:
        data["trajectory"][0].pop("minimise")
    data["trajectory"][1]["duration"] = 16.0
    data["trajectory"][2]["duration"] = 0.5
    data["control"]["rate_hz"] = 500.0
    data["state_rate_hz"] = 50.0
    return MissionSpec.model_validate(data)


@pytest.fixture(scope="module")
def problem(still_spec, chaser) -> still.StillApproachProblem:
    ff = FreeFloating(chaser)
    base, theta0 = start_configuration(start_state(still_spec, chaser))
    checker = checker_for(still_spec, chaser)
    assert checker is not None
    return still.StillApproachProblem(
        robot=chaser, ff=ff, base=base, theta0=theta0,
        goal_p=circle_start(still_spec.trajectory[1]),
        goal_r=base.rotation @ ff.evaluate(theta0).ee_rotation, step=APPROACH / (still.VIA_POINTS + 1),
        world=checker.world, margin=still_spec.safety_clearance)


def _central(f, x: np.ndarray, h: float) -> np.ndarray:
    cols = []
    for i in range(len(x)):
        e = np.zeros(len(x))
        e[i] = h
        cols.append((np.asarray(f(x + e)) - np.asarray(f(x - e))) / (2 * h))
    return np.array(cols).T


def test_gradients_match_finite_differences(problem):
    """Every derivative the search gives SLSQP, against central differences of the whole path
    (no composition, no piece sensitivity): attitude, landing, objective, clearances."""
    s = still._Search(problem)
    x = s.start_point() + 0.2 * np.random.default_rng(1).standard_normal(s.nx)
    g = s.gradients(x)
    for name in ("phi", "landing"):
        fd = _central(lambda y, name=name: s.values(y)[name].copy(), x, 1e-6)
        assert np.abs(g[name] - fd).max() < 1e-7 * max(1.0, np.abs(fd).max()), name
    fd = _central(s.objective, x, 1e-6)
    assert np.allclose(s.objective_gradient(x), fd, atol=1e-5 * np.abs(fd).max())
    # coal's distances jump by ~1e-7 m between nearby poses: a 1e-3 rad difference step
    fd = _central(lambda y: s.values(y)["clearance"].copy(), x, 1e-3)
    assert np.abs(g["clearance"] - fd).max() < 3e-3 * max(1.0, np.abs(fd).max())


@pytest.mark.parametrize("theta", [
    [2.651, -0.215, -1.65, -0.563, 4.849, 0.403],  # the detector deep in the target (−0.27 m)
    [3.838, -0.528, -2.152, 0.547, 3.249, 0.501],  # the detector through link4 (−0.05 m)
    [3.054, -0.698, -2.094, 0.0, 4.189, 0.087],  # the paper's start, every pair apart
])
def test_clearance_gradient_from_witness_points(problem, theta):
    """n = (p_b − p_a)/d holds in penetration too (the witness points swap sides)."""
    s = still._Search(problem)
    field = s.field
    theta = np.array(theta)
    rot = pin.exp3(np.array([0.05, -0.1, 0.02]))
    _, g_theta, g_eta = field.gradient(theta, rot)
    h = 1e-3
    fd_theta = [(field.value(theta + h * e, rot) - field.value(theta - h * e, rot)) / (2 * h)
                for e in np.eye(6)]
    fd_eta = [(field.value(theta, rot @ pin.exp3(h * e)) - field.value(theta, rot @ pin.exp3(-h * e)))
              / (2 * h) for e in np.eye(3)]
    assert np.allclose(g_theta, fd_theta, atol=1e-3)
    assert np.allclose(g_eta, fd_eta, atol=1e-3)


def test_the_attitude_integrator_is_fourth_order(problem):
    ff, a = problem.ff, problem.theta0
    b = a + np.array([0.4, 0.6, -0.5, 0.3, 0.5, 0.2])
    exact = still.piece_rotations(ff, a, b, 256)[-1]
    errors = [np.linalg.norm(pin.log3(exact.T @ still.piece_rotations(ff, a, b, k)[-1])) for k in (2, 4, 8)]
    assert errors[0] / errors[1] > 12 and errors[1] / errors[2] > 12


@pytest.fixture(scope="module")
def line_approach(still_spec, chaser) -> tuple[list[RobotState], float]:
    """The straight-line approach of the same mission, flown (only the approach)."""
    plan = build_plan(shortened(still_spec, minimise=False), chaser)
    states = []
    sim = Simulation(plan, chaser)
    for state in sim.states():
        states.append(state)
        if state.t >= APPROACH:
            break
    return states, _rotation(states[0], states[-1])


@pytest.fixture(scope="module")
def still_flight(still_spec):
    spec = shortened(still_spec)
    states: list[RobotState] = []
    result = run_mission(spec, [states.append])
    return spec, result, states


def _rotation(a: RobotState, b: RobotState) -> float:
    return float(rotation_angle(quaternion_to_matrix(a.base.quaternion).T
                                @ quaternion_to_matrix(b.base.quaternion)))


def test_the_flown_approach_turns_the_carrier_far_less(still_flight, line_approach, chaser):
    spec, result, states = still_flight
    line_states, line_rotation = line_approach
    assert line_states[-1].t == pytest.approx(APPROACH)
    assert math.degrees(line_rotation) == pytest.approx(9.39, abs=0.01)  # the issue's ~9.4 deg
    end = next(s for s in states if abs(s.t - APPROACH) < 1e-9)
    rotation = _rotation(states[0], end)
    assert rotation < line_rotation / 5
    assert math.degrees(rotation) < 1.1  # 1.05 deg on the chaser
    # The flight turns the base as the planner predicted (its path integral, fine Magnus).
    plan = result.plan
    approach = plan.segments[0]
    assert (approach.type, approach.label) == ("joints", "approach")
    ff = FreeFloating(chaser)
    predicted = still.path_rotation(ff, [np.array(w) for w in approach.waypoints], still.FINE_SUBSTEPS)
    assert rotation == pytest.approx(float(np.linalg.norm(pin.log3(predicted))), abs=1e-8)


def test_the_still_approach_lands_on_the_circle_and_the_circle_flies_as_before(still_flight):
    spec, result, states = still_flight
    s = result.summary
    assert (s.status, s.verdict) == ("completed", "safe"), s.failure
    assert s.collision.min_distance >= spec.safety_clearance
    assert s.rate_limited_steps == 0
    assert s.max_err_pos <= 5e-4 and s.max_err_rot_deg <= 0.05  # the paper mission's bounds
    assert s.max_momentum < 1e-12 and s.max_com_drift <= 1e-6
    # at the circle's start the probe is where the circle begins, with the start's orientation
    end = next(st for st in states if abs(st.t - APPROACH) < 1e-9)
    assert np.linalg.norm(np.array(end.ee.position) - circle_start(spec.trajectory[1])) < 1e-6
    assert rotation_angle(quaternion_to_matrix(end.ee.quaternion).T
                          @ quaternion_to_matrix(states[0].ee.quaternion)) < 1e-6
    # the joints pass the planned vertices (at rest there)
    ref = CompiledPlan(result.plan)
    approach = result.plan.segments[0]
    for k, w in enumerate(approach.waypoints):
        at = next(st for st in states if abs(st.t - k * approach.step) < 1e-9)
        assert np.allclose(at.q, w, atol=1e-9)
        if k < len(approach.waypoints) - 1:  # at the last vertex the circle begins
            assert np.allclose(ref.at(at.t).joints, w)
        assert np.abs(at.dq).max() < 1e-3  # the rate held over the step starting at a vertex
    # the closed circle is reported as before: the probe back, the carrier not
    (closure,) = s.circles
    assert closure.ee_return_error < 1e-6
    assert 1.0 < closure.base_rotation_deg < 2.5
    peaks = np.array([p.peak / p.limit for p in s.torque_peaks])
    assert (peaks < still.TORQUE_MARGIN).all()


def test_an_unknown_objective_is_a_clear_error(still_spec):
    data = still_spec.model_dump(exclude_none=True)
    data["trajectory"][0]["minimise"] = "drift"
    with pytest.raises(MissionFileError, match=r"m.yaml: trajectory\[0\].approach.minimise: 'drift' "
                       r"is not something an approach can minimise: the choice is base-rotation"):
        parse_mission(data, "m.yaml")


def test_minimise_needs_the_joints(still_spec, chaser):
    data = still_spec.model_dump(exclude_none=True)
    data["trajectory"].insert(0, {"type": "line", "duration": 3.0,
                                  "to": {"position": [2.1, -0.15, 0.8], "rpy": [-3.09, -0.52, -2.95]}})
    with pytest.raises(PlanningError, match=r"trajectory\[1\] \(approach\): minimise needs the joints"):
        build_plan(MissionSpec.model_validate(data), chaser)


def test_an_approach_too_short_for_the_rate_limits_fails_rate_limit(still_spec, chaser):
    data = still_spec.model_dump(exclude_none=True)
    data["trajectory"][0]["duration"] = 2.0
    with pytest.raises(PlanningError, match=r"trajectory\[0\] \(approach\): minimise base-rotation: "
                       r"the path needs 3.\d\d times a joint's velocity limit") as err:
        build_plan(MissionSpec.model_validate(data), chaser)
    assert err.value.reason == "rate-limit"


@pytest.mark.slow
def test_the_preset_against_the_paper_mission(still_spec, paper_run):
    """The whole preset (85 s at 1 kHz) against the straight-line paper mission: docs/physics.md's
    table."""
    states: list[RobotState] = []
    result = run_mission(still_spec, [states.append])
    s, line = result.summary, paper_run.summary
    assert (s.status, s.verdict) == ("completed", "safe")
    assert s.max_err_pos <= 5e-4 and s.max_err_rot_deg <= 0.05
    at = next(i for i, st in enumerate(states) if abs(st.t - APPROACH) < 1e-9)
    line_at = next(i for i, st in enumerate(paper_run.states) if abs(st.t - APPROACH) < 1e-9)
    rotation = _rotation(states[0], states[at])
    line_rotation = _rotation(paper_run.states[0], paper_run.states[line_at])
    assert rotation < line_rotation / 5
    assert s.base_rotation_deg < line.base_rotation_deg / 4  # 2.45 vs 10.74 deg
    assert s.circles[0].base_rotation_deg == pytest.approx(1.69, abs=0.01)
    assert s.collision.min_distance == pytest.approx(0.0533, abs=5e-4)
