"""The mission loop: DESIGN's invariants on the paper mission and on random robots and paths,
and missions that cannot be done."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from services.messages import MissionSpec, RobotState
from services.simulate import run_mission
from tests.support import random_robot
from tests.support.missions import elbow_near_its_limit, short_paper, variant


@pytest.fixture(scope="module")
def paper(paper_run):
    return paper_run  # the session's one run of the whole paper mission, with its states


def test_paper_mission_completes(paper):
    s = paper.summary
    assert s.status == "completed" and s.failure is None
    assert s.duration == pytest.approx(85.0)
    assert s.steps == 85000 and s.states == 8501 == len(paper.states)
    assert s.rate_limited_steps == 0


def test_every_state_is_a_valid_message(paper):
    for state in paper.states[::250]:
        assert RobotState.model_validate_json(state.model_dump_json()) == state


def test_tracking_within_half_a_millimetre_and_005_degrees(paper):
    s = paper.summary
    assert s.max_err_pos <= 0.5e-3
    assert s.max_err_rot_deg <= 0.05
    errs = [st.err_pos for st in paper.states]
    assert max(errs) <= s.max_err_pos  # the summary saw every step, the states a sample


def test_the_probe_error_is_measured_not_assumed(paper, chaser):
    """err_pos is |reference − probe| with the probe from forward kinematics of the state."""
    m, d = chaser.model, chaser.model.createData()
    for state in paper.states[::500]:
        q = np.r_[state.base.position, state.base.quaternion, state.q]
        pin.framesForwardKinematics(m, d, q)
        p = d.oMf[chaser.ee_frame_id].translation
        assert np.allclose(p, state.ee.position, atol=1e-12)
        assert np.linalg.norm(np.array(state.ee_ref.position) - p) == pytest.approx(state.err_pos,
                                                                                    abs=1e-12)


def test_momentum_stays_zero(paper, chaser):
    """Recomputed from each state with CRBA (another algorithm than the one that moved it)."""
    m, d = chaser.model, chaser.model.createData()
    worst = 0.0
    for state in paper.states[::100]:
        q = np.r_[state.base.position, state.base.quaternion, state.q]
        mass = pin.crba(m, d, q)
        mass = np.triu(mass) + np.triu(mass, 1).T
        h = mass[:6] @ np.r_[state.base_twist, state.dq]
        worst = max(worst, float(np.abs(h).max()))
    assert worst < 1e-10
    assert paper.summary.max_momentum < 1e-10


def test_centre_of_mass_stays_fixed(paper, chaser):
    m, d = chaser.model, chaser.model.createData()
    coms = []
    for state in paper.states[::50]:
        q = np.r_[state.base.position, state.base.quaternion, state.q]
        coms.append(pin.centerOfMass(m, d, q).copy())
    coms = np.array(coms)
    assert np.abs(coms - coms[0]).max() <= 1e-6
    assert paper.summary.max_com_drift <= 1e-6
    # while the base itself moves by centimetres
    base = np.array([s.base.position for s in paper.states])
    assert np.abs(base - base[0]).max() > 5e-3


def test_closed_circle_brings_the_probe_back_but_not_the_base(paper):
    (c,) = paper.summary.circles
    assert (c.t_start, c.t_end) == (20.0, 80.0)
    assert c.ee_return_error < 1e-6
    assert c.base_rotation_deg > 0.5  # the non-holonomic drift, in degrees
    by_t = {round(s.t, 6): s for s in paper.states}
    a, b = by_t[20.0], by_t[80.0]
    qa = pin.Quaternion(a.base.quaternion[3], *a.base.quaternion[:3])
    qb = pin.Quaternion(b.base.quaternion[3], *b.base.quaternion[:3])
    angle = math.degrees(qa.angularDistance(qb))
    assert angle == pytest.approx(c.base_rotation_deg, rel=1e-9)
    assert np.linalg.norm(np.array(a.q) - np.array(b.q)) > 1e-3  # the joints do not return either


@pytest.mark.slow  # the short mission at 500 Hz and at 2 kHz
def test_finer_steps_change_little(paper_spec):
    """Convergence: the short mission at 500 Hz and 2 kHz ends in the same base pose. What
    differs is the joint path the controller takes (its tracking error is O(dt), ~1e-7 m), not
    the integration (O(dt⁴), far below): 1e-5 deg is that path difference."""
    a = run_mission(short_paper(paper_spec, 500.0)).summary
    b = run_mission(short_paper(paper_spec, 2000.0)).summary
    assert a.status == b.status == "completed"
    assert a.base_rotation_deg == pytest.approx(b.base_rotation_deg, abs=2e-5)
    assert a.base_translation == pytest.approx(b.base_translation, abs=1e-7)


def test_joint_limit_ends_the_mission(chaser):
    s = run_mission(elbow_near_its_limit(chaser, [-0.1, 0, 0])).summary
    assert s.status == "failed" and s.failure.reason == "joint-limit"
    assert s.failure.detail.startswith("joint3 would leave [-170.0, 170.0] deg")
    assert 0.1 < s.failure.time < 3.0
    j3 = s.joint_ranges[2]
    assert j3.min_deg >= -170.0  # stopped before it left


def test_singular_mission(chaser):
    """Stretching the elbow straight: σ_min → 0, damping keeps it bounded, and it fails."""
    s = run_mission(elbow_near_its_limit(chaser, [0.1, 0, 0])).summary
    assert s.status == "failed" and s.failure.reason == "singular"
    assert s.min_sigma < 0.02
    assert "near a singularity" in s.failure.detail


def test_same_start_other_way_completes_under_damping(chaser):
    """Next to the straight elbow, the damped least squares keep the error bounded: the
    mission completes, less precisely than away from the singularity."""
    s = run_mission(elbow_near_its_limit(chaser, [0, -0.1, 0])).summary
    assert s.status == "completed"
    assert s.min_sigma < 0.02  # the damping was active
    assert s.max_err_pos < 0.01


def test_too_fast_a_circle_fails_with_rate_limit_at_the_first_command_over_it(paper_spec):
    """The motors cannot go that fast: the first command over a joint's velocity limit ends
    the mission, naming the joint (before, the rates were scaled down and the tracking failed
    later). (At 2 s the circle's first acceleration needs more torque than joint 1 has.)"""
    spec = variant(short_paper(paper_spec), trajectory__1__duration=4.0)
    states: list = []
    s = run_mission(spec, [states.append]).summary
    assert (s.status, s.failure.reason) == ("failed", "rate-limit")
    assert "rad/s, over its velocity limit of 0.35 rad/s" in s.failure.detail
    last = states[-1]
    assert last.rate_limited and last.t == s.failure.time and max(map(abs, last.dq)) > 0.35
    assert not any(x.rate_limited for x in states[:-1]) and s.rate_limited_steps == 1


def test_unreachable_mission_fails_before_moving(paper_spec):
    spec = variant(paper_spec, trajectory__1__frame__position=[4.0, 0.0, 0.0])
    s = run_mission(spec).summary
    assert s.status == "failed" and s.failure.reason == "unreachable" and s.steps == 0


def test_unknown_robot_is_a_failed_mission(paper_spec):
    s = run_mission(variant(paper_spec, robot="hubble")).summary
    assert s.failure.reason == "invalid" and "robot: unknown robot 'hubble'" in s.failure.detail


@given(robot=random_robot.robots, dx=st.floats(-0.05, 0.05), dz=st.floats(-0.05, 0.05))
@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
def test_random_robots_keep_the_invariants(tmp_path: Path, robot, dx, dz):
    """Any chain, a small Cartesian move (6+ joints) or a joint path: momentum zero, CoM
    fixed, and the reference tracked when the arm can do it."""
    urdf, q0, p = random_robot.posed(tmp_path, *robot)
    goal = (p.translation + [dx, 0.02, dz]).tolist()
    spec = MissionSpec.model_validate({
        "id": "random", "robot": str(urdf), "initial": {"joints": q0.tolist()},
        "trajectory": [{"type": "line", "duration": 2.0,
                        "to": {"position": goal, "rotation": p.rotation.tolist()}},
                       {"type": "hold", "duration": 0.2}],
        "control": {"rate_hz": 500, "max_error_position": 0.05, "max_error_rotation_deg": 10},
        "state_rate_hz": 50})
    states: list[RobotState] = []
    s = run_mission(spec, [states.append]).summary
    assert s.max_momentum < 1e-8
    assert s.max_com_drift < 1e-6
    if s.status == "completed" and s.min_sigma > 0.05:
        assert s.max_err_pos < 1e-3


@pytest.fixture(scope="module")
def paper_stow():
    """models/missions/paper-stow.yaml flown whole (102 s at 1 kHz), with its states."""
    from services.messages import load_mission
    from tests.support.paths import PAPER

    spec = load_mission(PAPER.parent / "paper-stow.yaml")
    states: list[RobotState] = []
    result = run_mission(spec, [states.append])
    return spec, result, states


def test_the_paper_mission_then_the_stow_ends_stowed_and_safe(paper_stow, chaser):
    """The paper's phase 3: after the closed circle the arm parks in the SRDF's stowed pose,
    within its rate and torque limits, the collision verdict still SAFE, and the carrier's turn
    over the stow reported."""
    spec, result, states = paper_stow
    s = result.summary
    assert (s.status, s.verdict, s.failure) == ("completed", "safe", None)
    assert s.collision.min_distance > spec.safety_clearance
    assert s.duration == pytest.approx(102.0) and s.rate_limited_steps == 0
    by_t = {round(x.t, 6): x for x in states}
    for t in (100.0, 102.0):  # the stow's end, and the hold after it
        assert np.abs(np.array(by_t[t].q) - chaser.stowed).max() <= 1e-6
    assert np.abs(np.array(states[-1].dq)).max() <= 1e-9  # at rest
    # Every joint within its rate and effort limits, in every state and in the summary.
    assert max(np.abs(np.array(x.dq) / chaser.rate_limit).max() for x in states) < 1.0
    assert all(p.peak < p.limit for p in s.torque_peaks)
    stowing = [x for x in states if x.segment == "stow"]
    assert stowing[0].t == pytest.approx(80.0) and stowing[-1].t == pytest.approx(99.99)
    assert max(np.abs(np.array(x.dq) / chaser.rate_limit).max() for x in stowing) > 0.5
    # The carrier's rotation over the stow: the summary's, and the states' own.
    (stow,) = s.stows
    assert (stow.t_start, stow.t_end) == (80.0, 100.0) and stow.joint_error <= 1e-6
    ra = pin.Quaternion(np.array(by_t[80.0].base.quaternion)).toRotationMatrix()
    rb = pin.Quaternion(np.array(by_t[100.0].base.quaternion)).toRotationMatrix()
    turned = math.degrees(np.linalg.norm(pin.log3(ra.T @ rb)))
    assert stow.base_rotation_deg == pytest.approx(turned, abs=1e-9)
    assert 5.0 < stow.base_rotation_deg < 60.0  # attitude control off: the stow turns it
    from services.simulate.pipeline import describe
    assert any(line.startswith("stow 80.0-100.0 s: arm at the stowed joints within ")
               for line in describe(s))


def test_a_stow_for_a_robot_without_a_stowed_pose_fails_invalid_and_the_cli_exits_2(
        tmp_path: Path, capsys):
    """Found while planning: the mission fails `invalid` naming the field, `flyalong simulate`
    exits 2 with it, and its summary says so."""
    import yaml

    from services.cli import main as cli_main
    from services.messages import MissionSummary
    from tests.support.paths import ROOT

    urdf = tmp_path / "nostow" / "nostow.urdf"
    urdf.parent.mkdir()
    urdf.write_text((ROOT / "models" / "chaser" / "chaser.urdf").read_text())
    mission = tmp_path / "m.yaml"
    mission.write_text(yaml.safe_dump({
        "id": "no-stow", "robot": str(urdf), "initial": {"joints_deg": [175, -40, -120, 0, 240, 5]},
        "trajectory": [{"type": "hold", "duration": 0.5}, {"type": "stow", "duration": 20}],
        "control": {"rate_hz": 100}}))
    code = cli_main(["simulate", str(mission), "--out", str(tmp_path / "out"), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith(f"flyalong: error: {mission}: trajectory[1] (stow): robot '{urdf}' has "
                          "no SRDF group_state 'stowed'"), err
    summary = MissionSummary.model_validate_json((tmp_path / "out" / "summary.json").read_text())
    assert (summary.status, summary.verdict, summary.failure.reason) == \
        ("failed", "unchecked", "invalid")
    assert summary.steps == 0
