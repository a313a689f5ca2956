"""A robot with reaction wheels in the viewer: Pinocchio's q with the wheels after the arm (the
rotors' nodes turn by the states' wheel angles), the wheels' speeds (rad/s and % of their top
speed), the attitude error and the phase flown in the status, the Wheels and Attitude plots,
and nothing new for a robot without wheels. The mission is the paper's four phases (approach,
circle, stow, restabilize) on chaser-wheels, shortened."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from services.geometry import quaternion_angle
from services.messages import MissionSpec, encode, load_mission
from services.robot import load_robot
from services.viewer import mission as ms
from services.viewer import model as vm
from services.viewer import panel as p
from services.viewer.robot_scene import build_scene, robot_q
from tests.support.missions import short_four_phases as shortened
from tests.support.missions import short_paper
from tests.support.paths import ROOT
from tests.support.viewer import browser_on, feed, mission_messages, write_mcap

ROTORS = ("/chaser/base/rotor1", "/chaser/base/rotor2", "/chaser/base/rotor3")
VIEW = "four-phases-short"


def short_four_phases() -> MissionSpec:
    """paper-four-phases shortened (tests.support.missions), the stow keeping its 20 s."""
    spec = shortened(load_mission(ROOT / "models" / "missions" / "paper-four-phases.yaml"),
                     stow=20.0)
    return spec.model_copy(update={"id": VIEW})


@pytest.fixture(scope="module")
def wheeled():
    return load_robot("chaser-wheels")


@pytest.fixture(scope="module")
def wheel_messages():
    return mission_messages(short_four_phases())


@pytest.fixture(scope="module")
def short_messages(paper_spec):
    return mission_messages(short_paper(paper_spec))


def states_of(messages) -> list:
    return [m for t, m in messages if t == "state"]


def fed(messages, mission_id: str = VIEW) -> vm.ViewerModel:
    model = vm.ViewerModel()
    feed(model, messages, mission_id)
    return model


# ---- q and the scene


def test_q_has_the_wheels_after_the_arm_and_the_rotors_turn(wheeled, wheel_messages):
    """robot_q of chaser-wheels is Pinocchio's q (nq 16: base 7, arm 6, wheels 3); composing
    the scene tree's poses gives every link's pose at that q, the rotors turned about their
    axes by the wheels' angles; without the wheels' angles they are at 0."""
    assert wheeled.model.nq == 16 and wheeled.nw == 3
    tree = build_scene(wheeled.model, wheeled.urdf, "/chaser")
    paths = [n.path for n in tree.nodes]
    assert set(ROTORS) <= set(paths)
    data = wheeled.model.createData()
    states = states_of(wheel_messages)
    spun = 0
    for state in states[:: len(states) // 9] + states[-1:]:
        q = robot_q(wheeled.model, state.base.position, state.base.quaternion, state.q, state.wheels)
        assert q[7:13].tolist() == state.q and q[13:].tolist() == state.wheels
        pin.framesForwardKinematics(wheeled.model, data, q)
        world: dict[str, pin.SE3] = {}
        for path, position, wxyz in tree.poses(q):
            w, x, y, z = wxyz
            local = pin.SE3(pin.Quaternion(w, x, y, z).toRotationMatrix(), position)
            parent = path.rsplit("/", 1)[0]
            world[path] = world[parent] * local if parent in world else local
        probe = tree.node("probe")
        end = world[probe.path.rsplit("/", 1)[0]] * probe.placement
        assert np.allclose(end.translation, state.ee.position, atol=1e-9)
        for path, angle in zip(ROTORS, state.wheels, strict=True):
            rotor = wheeled.model.getFrameId(path.rsplit("/", 1)[1])
            assert np.allclose(world[path].homogeneous, data.oMf[rotor].homogeneous, atol=1e-9)
            local = dict((p_, w_) for p_, _, w_ in tree.poses(q))[path]
            assert 2 * math.acos(min(1.0, abs(local[0]))) == pytest.approx(
                abs(math.remainder(angle, 2 * math.pi)), abs=1e-9)
            spun += abs(math.remainder(angle, 2 * math.pi)) > 0.1
    assert spun  # the restabilize turned them
    last = states[-1]
    at_rest = robot_q(wheeled.model, last.base.position, last.base.quaternion, last.q)
    assert at_rest[13:].tolist() == [0.0, 0.0, 0.0]
    with pytest.raises(ValueError, match="wheels"):
        robot_q(wheeled.model, last.base.position, last.base.quaternion, last.q, last.wheels[:2])
    chaser = load_robot("chaser")
    assert robot_q(chaser.model, last.base.position, last.base.quaternion, last.q).shape == (13,)


# ---- the model


def test_the_model_keeps_the_wheels_the_attitude_error_and_the_phase(wheel_messages):
    model = fed(wheel_messages)
    v = model.missions[VIEW]
    states = states_of(wheel_messages)
    summary = next(m for t, m in wheel_messages if t == "summary")
    assert v.status == "completed" and v.states_received == len(states) and not v.problems
    assert v.robot.wheels == 3 and v.robot.wheel_rate_limit == pytest.approx((628.318531,) * 3)
    assert v.segments == ["approach", "circle", "stow", "restabilize"]
    w = v.robot.wheel_columns
    for state in states[:: len(states) // 11]:
        row = v.sample(state.t)
        assert row[w.angles].tolist() == state.wheels and row[w.rates].tolist() == state.wheel_rates
        assert row[w.torques].tolist() == state.wheel_torques
        assert v.segment_name(row) == state.segment
        if state.attitude_error is None:
            assert math.isnan(row[w.attitude_error])
        else:
            assert row[w.attitude_error] == state.attitude_error
        phase = v.phase(row)
        number = ["approach", "circle", "stow", "restabilize"].index(state.segment) + 1
        assert (phase.label, phase.number, phase.of) == (state.segment, number, 4)
        assert phase.attitude == ("slew" if state.segment == "restabilize" else "off")
    # How far from its goal: the summary's phases' figure at each phase's end.
    rows = v.states.view()
    goal = np.degrees(v.attitude_from_goal(rows))
    for phase in summary.phases:
        i = int(np.argmin(np.abs(rows[:, ms.T] - phase.t_end)))
        assert goal[i] == pytest.approx(phase.attitude_error_deg, abs=0.05), phase.label
    assert goal[-1] < 0.01  # settled: within the restabilize's tolerance
    pl = model.plots()
    assert pl.wheel_names == ("wheel1", "wheel2", "wheel3") and pl.wheel_rates.shape == (len(pl.t), 3)
    assert pl.joints_deg.shape[1] == 6  # the arm's joints only, not the wheels' columns
    peak = max(summary.wheel_peaks, key=lambda x: x.peak_speed)
    assert np.abs(pl.wheel_rates).max() == pytest.approx(peak.peak_speed, rel=0.05)
    assert np.isfinite(pl.attitude_error_deg).all() and pl.attitude_error_deg.max() > 10.0


def test_the_status_says_the_phase_the_attitude_error_and_the_wheels(wheel_messages):
    model = fed(wheel_messages)
    v = model.missions[VIEW]
    states = states_of(wheel_messages)
    model.control("pause")
    circle = next(s for s in states if s.segment == "circle" and s.t >= 12.0)
    model.control("seek", circle.t)
    lines = p.wheel_lines(model.frame().state, v)
    turned = math.degrees(quaternion_angle(states[0].base.quaternion, circle.base.quaternion))
    assert lines[0] == "phase **circle** (2 of 4), attitude off"
    assert lines[1] == f"attitude control off · {p.format_deg(turned)} from the start attitude"
    assert lines[2] == "wheels 0 · 0 · 0 rad/s (0 · 0 · 0 % of top speed)"
    fastest = max((s for s in states if s.segment == "restabilize"),
                  key=lambda s: max(map(abs, s.wheel_rates)))
    model.control("seek", fastest.t)
    status = p.status_markdown(model.frame(), v)
    assert "phase **restabilize** (4 of 4), attitude slew" in status
    plan = next(m for t, m in wheel_messages if t == "plan")
    assert f"of up to {plan.duration:.1f} s)" in status  # the restabilize's longest: it ends when settled
    error = p.format_deg(math.degrees(fastest.attitude_error))
    assert f"attitude error {error} · " in status and "° from its goal" in status
    rates = " · ".join(f"{x:.3g}" for x in fastest.wheel_rates)
    shares = " · ".join(f"{abs(x) / 628.318531 * 100:.2g}" for x in fastest.wheel_rates)
    assert f"wheels {rates} rad/s ({shares} % of top speed)" in status
    assert max(abs(x) for x in fastest.wheel_rates) > 10  # the slew's peak: rad/s
    assert p.format_deg(1.2e-11) == "1.20e-11°" and p.format_deg(15.76) == "15.8°"


def test_nothing_new_for_a_robot_without_wheels(short_messages):
    """The chaser's mission: its rows, status and plots as they were (the compiled reader
    still takes its states: no wheel columns)."""
    model = fed(short_messages, "paper-short")
    v = model.missions["paper-short"]
    assert v.robot.wheels == 0 and v.robot.columns == ms.Q + 6 and v.states.columns == ms.Q + 6
    f = model.frame()
    assert p.wheel_lines(f.state, v) == [] and v.phase(f.state) is None
    status = p.status_markdown(f, v)
    assert "wheel" not in status and "phase" not in status and "attitude" not in status
    assert "(received 24.50 of 24.5 s)" in status
    pl = model.plots()
    assert pl.wheel_rates is None and pl.attitude_error_deg is None and pl.wheel_names == ()


def test_a_state_with_the_wrong_wheels_is_a_problem(wheel_messages):
    model = vm.ViewerModel()
    flown = [(t, m) for t, m in wheel_messages if t in ("spec", "plan")]
    states = states_of(wheel_messages)
    feed(model, flown + [("state", s) for s in states[:5]], VIEW)
    bad = states[5].model_copy(update={"wheel_rates": [1.0, 2.0]})
    model.ingest(VIEW, "state", encode(bad))
    nan = states[6].model_copy(update={"wheels": [0.0, float("nan"), 0.0]})
    model.ingest(VIEW, "state", encode(nan))
    v = model.missions[VIEW]
    assert v.states_received == 7 and v.states_rejected == 2 and v.states.count == 5
    assert "2 speeds" in v.problems["state"].text or "non-finite" in v.problems["state"].text
    assert v.problems["state"].count == 2
    model.ingest(VIEW, "state", encode(states[7]))  # the rest of the stream goes on
    assert v.states.count == 6


# ---- the GUI on a real viser server


def render_now(app, b) -> None:
    """One render with the texts and the plots of browser `b` due (they are sent at 4 and 2 Hz)."""
    b._texts.last = b._plots.last = -1e18
    app.render()


@pytest.mark.system  # a viser server on a port
def test_the_gui_shows_the_wheels_and_drops_them_for_a_robot_without(tmp_path, wheel_messages,
                                                                     short_messages, wheeled):
    """A wheeled recording: the status has its phase, attitude error and wheel speeds, the
    plots' panel gains the Wheels and Attitude tabs (their charts the model's plots), the
    rotors' nodes turn; the chaser's recording then: the tabs go, the status is as before."""
    from services.viewer.app import ViewerApp
    from services.viewer.recording import load_recording
    from tests.support.system import free_port

    wheels_file = write_mcap(tmp_path / "four.mcap", VIEW, wheel_messages)
    chaser_file = write_mcap(tmp_path / "short.mcap", "paper-short", short_messages)
    model = vm.ViewerModel()
    app = ViewerApp(model, port=free_port(), recordings=tmp_path)
    try:
        with browser_on(app) as b:
            [view] = load_recording(model, wheels_file)
            model.control("live", watch=b.watch)  # its end: the restabilize, settled
            render_now(app, b)
            status = b.gui.status.content
            assert "phase **restabilize** (4 of 4), attitude slew" in status
            assert "% of top speed)" in status and "from its goal" in status
            assert set(b.plotter.wheel_tabs) == {"wheels", "attitude"}
            pl = model.plots(watch=b.watch)
            labels, chart = b.plotter.charts["wheels"]
            assert labels == ("wheel1", "wheel2", "wheel3")
            assert np.allclose(chart.data[1], pl.wheel_rates[:, 0]) and np.allclose(chart.data[0], pl.t)
            labels, chart = b.plotter.charts["attitude"]
            assert np.allclose(chart.data[1], pl.attitude_error_deg)
            last = states_of(wheel_messages)[-1]
            for path, angle in zip(ROTORS, last.wheels, strict=True):
                w = b.scene.nodes[path].wxyz[0]
                assert 2 * math.acos(min(1.0, abs(w))) == pytest.approx(
                    abs(math.remainder(angle, 2 * math.pi)), abs=1e-6)
            load_recording(model, chaser_file)
            model.control("live", watch=b.watch)
            render_now(app, b)
            status = b.gui.status.content
            assert "paper-short" in status and "wheels" not in status and "phase" not in status
            assert b.plotter.wheel_tabs == {} and "wheels" not in b.plotter.charts
            assert set(b.gui.plots) == {"joints", "drift", "clearance"}
            model.select(view, watch=b.watch)  # and back: the tabs again
            render_now(app, b)
            assert set(b.plotter.wheel_tabs) == {"wheels", "attitude"}
    finally:
        app.close()
