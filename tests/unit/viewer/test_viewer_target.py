"""A target that moves, in the viewer: the target is drawn where each state puts it (live and
from a recording), and the World switch draws the mission in LVLH (its frame) or in the
inertial view (services.viewer.world), where an inertially still chaser keeps its attitude and
a tumbling target only spins."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from services.geometry import quaternion_to_matrix
from services.viewer import mission as ms
from services.viewer import model as vm
from services.viewer.recording import load_recording
from services.viewer.world import INERTIAL, LVLH, World
from tests.support.missions import moving_target
from tests.support.viewer import ManualClock, browser_on, feed, mission_messages, write_mcap

SPIN = 2.0  # deg/s about the target's symmetry axis (a principal axis: ω stays)
ID = "moving-target"


@pytest.fixture(scope="module")
def tumbling():
    return mission_messages(moving_target({"tumbling": {"rate_deg_s": [0.0, 0.0, SPIN]}},
                                          duration=20.0))


def states_of(messages) -> list:
    return [m for t, m in messages if t == "state"]


def plan_of(messages):
    return next(m for t, m in messages if t == "plan")


def at(model: vm.ViewerModel, t: float) -> vm.Frame:
    model.control("seek", t)
    return model.frame()


def angle(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(pin.log3(a.T @ b)))


def test_the_world_map_turns_lvlh_at_the_orbital_rate(tumbling):
    plan = plan_of(tumbling)
    n, o = plan.orbit.mean_motion, np.array(plan.orbit.origin)
    world = World.of(plan, INERTIAL)
    assert world.turns and not World.of(plan, LVLH).turns and not World.of(None, INERTIAL).turns
    # A point fixed in LVLH goes round the origin at +n; the origin stays; z is the axis.
    p = o + [1.0, 0.0, 0.5]
    got = world.points(np.array([p, p, o]), np.array([0.0, 100.0, 100.0]))
    assert np.allclose(got[0], p, atol=1e-15)
    assert np.allclose(got[1], o + [math.cos(n * 100), math.sin(n * 100), 0.5], atol=1e-12)
    assert np.allclose(got[2], o, atol=1e-12)
    # A body that turns at −n in LVLH (inertially still) keeps its attitude.
    r0 = pin.utils.rpyToMatrix(0.3, -0.2, 1.0)
    for t in (0.0, 50.0, 600.0):
        _, r = world.pose(p, pin.utils.rotate("z", -n * t) @ r0, t)
        assert angle(r, r0) < 1e-12
    # A state row: the base pose, probe and centres of mass all turned, the rest as it was.
    row = np.arange(ms.Q + 6, dtype=float)
    row[ms.T], row[ms.BASE_Q] = 100.0, [0.0, 0.0, math.sin(0.1), math.cos(0.1)]
    out = world.row(row)
    for cols in (ms.BASE, ms.EE, ms.COM, ms.BASE_COM):
        assert np.allclose(out[cols], world.points(row[None, cols], 100.0)[0], atol=1e-12)
    assert angle(quaternion_to_matrix(out[ms.BASE_Q]),
                 pin.utils.rotate("z", n * 100) @ quaternion_to_matrix(row[ms.BASE_Q])) < 1e-12
    assert np.array_equal(out[ms.Q:], row[ms.Q:]) and out[ms.SEQ] == row[ms.SEQ]


def test_the_target_is_drawn_where_each_state_puts_it(tumbling):
    model = vm.ViewerModel(clock=ManualClock())
    feed(model, tumbling, ID)
    states = states_of(tumbling)
    for s in states[::20]:
        f = at(model, s.t)
        assert np.allclose(f.target_position, s.target_pose.position, atol=1e-15)
        assert angle(f.target_rotation, quaternion_to_matrix(s.target_pose.quaternion)) < 1e-12
    first, last = at(model, 0.0), at(model, 20.0)
    turned = angle(first.target_rotation, last.target_rotation)
    assert math.degrees(turned) == pytest.approx(SPIN * 20.0, abs=1.5)  # and the orbit's 1.3°


def test_in_the_inertial_world_the_target_only_spins_and_the_chaser_keeps_still(tumbling):
    model = vm.ViewerModel(clock=ManualClock())
    feed(model, tumbling, ID)
    plan = plan_of(tumbling)
    r0 = plan.target.pose.matrix()
    model.set_world(INERTIAL)
    base0 = at(model, 0.0).state[ms.BASE_Q].copy()
    keys = set()
    for s in states_of(tumbling)[::20]:
        f = at(model, s.t)
        keys.add(f.key)
        spun = r0 @ pin.utils.rotate("z", math.radians(SPIN) * s.t)
        assert angle(f.target_rotation, spun) < 1e-9
        assert np.allclose(f.target_position, plan.target.pose.position, atol=1e-12)
        assert angle(quaternion_to_matrix(f.state[ms.BASE_Q]), quaternion_to_matrix(base0)) < 1e-9
    # Back to LVLH: the chaser turns by −n t there, and the robot is drawn again (a new key).
    model.set_world(LVLH)
    f = at(model, 20.0)
    assert f.key not in keys
    turn = pin.log3(quaternion_to_matrix(base0).T @ quaternion_to_matrix(f.state[ms.BASE_Q]))
    assert np.allclose(turn, [0.0, 0.0, -plan.orbit.mean_motion * 20.0], atol=1e-9)
    with pytest.raises(ValueError):
        model.set_world("ECI")


def test_the_lines_are_drawn_each_point_at_its_own_time(tumbling):
    """The carrier's trail in the inertial world is each state's carrier CoM turned at that
    state's time, not all at the play head's."""
    # A planned path (a hold plans none): a straight line over the 20 s.
    plan = plan_of(tumbling).model_copy(update={
        "path": [[1.0 + 0.05 * k, -0.2, 0.8] for k in range(21)],
        "path_times": [float(k) for k in range(21)]})
    model = vm.ViewerModel(clock=ManualClock())
    feed(model, [(t, plan if t == "plan" else m) for t, m in tumbling], ID)
    model.set_world(INERTIAL)
    model.control("seek", 20.0)
    ov = model.overlays(20.0)
    world = World.of(plan, INERTIAL)
    rows = model.missions[ID].states.view()
    assert np.allclose(ov.trail, world.points(rows[:, ms.BASE_COM], rows[:, ms.T]), atol=1e-12)
    assert np.allclose(ov.trace, world.points(rows[:, ms.EE], rows[:, ms.T]), atol=1e-12)
    assert not np.allclose(ov.trail, world.points(rows[:, ms.BASE_COM], 20.0), atol=1e-4)
    assert np.allclose(ov.path, world.points(plan.path, plan.path_times), atol=1e-12)
    assert not np.allclose(ov.path, plan.path, atol=1e-4)


def test_a_recording_plays_the_target_moving(tumbling, tmp_path):
    path = write_mcap(tmp_path / "tumbling.mcap", ID, tumbling)
    model = vm.ViewerModel(clock=ManualClock())
    [view] = load_recording(model, path)
    states = states_of(tumbling)
    for s in (states[0], states[100], states[-1]):
        f = at(model, s.t)
        assert f.view_id == view
        assert angle(f.target_rotation, quaternion_to_matrix(s.target_pose.quaternion)) < 1e-12


def test_a_still_target_stays_where_the_spec_puts_it_and_turns_in_the_inertial_world():
    messages = mission_messages(moving_target("lvlh", duration=10.0, mission_id="still-target"))
    model = vm.ViewerModel(clock=ManualClock())
    feed(model, messages, "still-target")
    spec = next(m for t, m in messages if t == "spec")
    n = plan_of(messages).orbit.mean_motion
    assert model.missions["still-target"].targets is None
    for world, turn in ((LVLH, 0.0), (INERTIAL, n * 10.0)):
        model.set_world(world)
        f = at(model, 10.0)
        assert angle(f.target_rotation, pin.utils.rotate("z", turn) @ spec.target.pose.matrix()) < 1e-12


@pytest.mark.system  # a viser server on a port
def test_the_scene_moves_the_target_and_the_world_switch_turns_it(tumbling, tmp_path):
    """The viser scene of a tumbling target's recording: the /target node at each state's
    pose; the View folder's World set to inertial (as a browser sets it), the target's node only
    spins and the carrier's node keeps its attitude."""
    from services.geometry import from_wxyz
    from services.viewer.app import ViewerApp
    from tests.support.system import free_port

    model = vm.ViewerModel()
    app = ViewerApp(model, port=free_port(), recordings=tmp_path)
    try:
        with browser_on(app) as b:
            load_recording(model, write_mcap(tmp_path / "tumbling.mcap", ID, tumbling))
            plan, states = plan_of(tumbling), states_of(tumbling)
            node = lambda path: quaternion_to_matrix(from_wxyz(b.scene.nodes[path].wxyz))  # noqa: E731
            target = lambda: quaternion_to_matrix(from_wxyz(b.scene.target_node.wxyz))  # noqa: E731
            for s in (states[0], states[100], states[-1]):
                model.control("seek", s.t, watch=b.watch)
                app.render()
                assert angle(target(), quaternion_to_matrix(s.target_pose.quaternion)) < 1e-6
                assert np.allclose(b.scene.target_node.position, s.target_pose.position, atol=1e-6)
            assert b.gui.world.value == LVLH
            b.gui.world.value = INERTIAL
            assert b.watch.world == INERTIAL and model.world == LVLH  # this browser's own
            carrier0 = None
            for s in (states[0], states[100], states[-1]):
                model.control("seek", s.t, watch=b.watch)
                app.render()
                spun = plan.target.pose.matrix() @ pin.utils.rotate("z", math.radians(SPIN) * s.t)
                assert angle(target(), spun) < 1e-6
                carrier0 = node("/chaser/base") if carrier0 is None else carrier0
                assert angle(node("/chaser/base"), carrier0) < 1e-6
            b.gui.world.value = LVLH
            app.render()
            turn = pin.log3(carrier0.T @ node("/chaser/base"))
            assert np.allclose(turn, [0.0, 0.0, -plan.orbit.mean_motion * states[-1].t], atol=1e-6)
    finally:
        app.close()
