"""The viewer's pure core, without a browser: the bounded history, the play head, the scene
tree and its kinematics, what the model draws from a real mission's messages, bad input, and
reading MCAP recordings."""

from __future__ import annotations

import math
import time

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given
from hypothesis import strategies as st

from services.geometry import quaternion_angle
from services.messages import Clearance, MissionSpec, PairDistance, RobotState, encode
from services.robot import load_fixed, load_robot, resolve_urdf
from services.viewer import mission as ms
from services.viewer import model as vm
from services.viewer.history import History, thin
from services.viewer.playback import Playhead
from services.viewer.recording import RecordingError, load_recording, mission_topic, read_messages
from services.viewer.robot_scene import build_scene, robot_q
from tests.support.missions import short_paper
from tests.support.viewer import ManualClock, feed, mission_messages, write_mcap


@pytest.fixture(scope="module")
def short_messages(paper_spec):
    return mission_messages(short_paper(paper_spec))


# ---- history


def test_history_stays_bounded_and_covers_the_whole_stream():
    h = History(columns=2, capacity=64)
    nbytes = h.nbytes
    for i in range(100_000):
        h.append(np.array([i * 1e-3, i]))
        assert h.count <= 64
    assert h.nbytes == nbytes  # preallocated: memory fixed from the first row
    rows = h.view()
    assert rows[0, 0] == 0.0 and h.last is not None and h.last[1] == 99_999
    gaps = np.diff(rows[:, 1])
    assert np.all(gaps == gaps[0])  # evenly thinned
    assert rows[-1, 1] > 99_999 - 2 * gaps[0]  # up to the end
    assert h.at(50.0)[0] <= 50.0 < h.at(50.0)[0] + gaps[0] * 1e-3 + 1e-9
    assert h.at(1e9)[1] == 99_999  # past the end: the newest sample, kept or not


@given(st.sampled_from([4, 6, 8, 16]), st.lists(st.integers(0, 40), max_size=30))
def test_history_extend_is_append_of_each_row(capacity, sizes):
    one, block = History(columns=2, capacity=capacity), History(columns=2, capacity=capacity)
    i = 0
    for size in sizes:
        rows = np.array([[i + j, -(i + j)] for j in range(size)], float).reshape(-1, 2)
        for row in rows:
            one.append(row)
        block.extend(rows)
        i += size
        assert (block.count, block.stride, block.offered) == (one.count, one.stride, one.offered)
        assert block.view().tobytes() == one.view().tobytes()
        assert (block.last is None) == (one.last is None)
        if one.last is not None:
            assert block.last.tobytes() == one.last.tobytes()


def test_thin_keeps_ends():
    rows = np.arange(1000.0)[:, None]
    out = thin(rows, 10)
    assert len(out) == 10 and out[0, 0] == 0 and out[-1, 0] == 999


# ---- play head


def test_playhead_modes():
    ph = Playhead()
    assert ph.time(0.0, 0.0, 5.0) == 5.0  # live: the newest
    ph.pause(10.0, 0.0, 5.0)
    assert ph.time(20.0, 0.0, 9.0) == 5.0  # paused holds
    ph.seek(2.0, 20.0, 0.0, 9.0)
    assert ph.mode == "paused" and ph.time(25.0, 0.0, 9.0) == 2.0
    ph.set_speed(2.0, 25.0, 0.0, 9.0)
    ph.play(25.0, 0.0, 9.0)
    assert ph.time(26.0, 0.0, 9.0) == pytest.approx(4.0)  # 2x from 2 s
    ph.update(29.0, 0.0, 9.0, streaming=True)  # caught up with a live mission: live again
    assert ph.mode == "live"
    ph.pause(30.0, 0.0, 9.0)
    ph.seek(8.0, 30.0, 0.0, 9.0)
    ph.play(30.0, 0.0, 9.0)
    ph.update(31.0, 0.0, 9.0, streaming=False)  # a finished mission stops at its end
    assert ph.mode == "paused" and ph.time(40.0, 0.0, 9.0) == 9.0
    ph.play(40.0, 0.0, 9.0)  # at the end, play starts over
    assert ph.time(40.0, 0.0, 9.0) == 0.0


# ---- scene tree


def test_scene_tree_is_the_papers_fig3(chaser):
    tree = build_scene(chaser.model, chaser.urdf, "/chaser")
    paths = [n.path for n in tree.nodes]
    assert paths[0] == "/chaser/base"
    assert "/chaser/base/link1/link2/link3/link4/link5/end_detector" in paths
    assert paths[-1].endswith("/end_detector/probe")
    assert all(v.mesh is not None and v.mesh.is_file() for n in tree.nodes for v in n.visuals)
    assert len([n for n in tree.nodes if n.visuals]) == 7  # carrier, 5 links, detector
    fixed, _ = load_fixed("target")
    target = build_scene(fixed, resolve_urdf("target"), "/target")
    assert [n.path for n in target.nodes] == ["/target/target_bus"]


def test_nested_poses_compose_to_the_states_probe_pose(chaser, short_messages):
    """Composing each node's pose relative to its parent (what viser does with the tree) puts
    the probe where the kinematics service says it is."""
    tree = build_scene(chaser.model, chaser.urdf, "/chaser")
    states = [m for t, m in short_messages if t == "state"]
    for state in states[:: len(states) // 7]:
        q = robot_q(chaser.model, state.base.position, state.base.quaternion, state.q)
        world: dict[str, pin.SE3] = {}
        for path, position, wxyz in tree.poses(q):
            w, x, y, z = wxyz
            local = pin.SE3(pin.Quaternion(w, x, y, z).toRotationMatrix(), position)
            parent = path.rsplit("/", 1)[0]
            world[path] = world[parent] * local if parent in world else local
        probe = tree.node("probe")
        end = world[probe.path.rsplit("/", 1)[0]] * probe.placement
        assert np.allclose(end.translation, state.ee.position, atol=1e-9)
        x, y, z, w = state.ee.quaternion
        assert np.allclose(end.rotation, pin.Quaternion(w, x, y, z).toRotationMatrix(), atol=1e-9)


# ---- the model on a real mission


def test_model_draws_a_real_mission(short_messages):
    clock = ManualClock()
    model = vm.ViewerModel(clock=clock)
    feed(model, short_messages)
    assert model.selected == "paper-short"  # a new live mission is shown by itself
    v = model.missions["paper-short"]
    states = [m for t, m in short_messages if t == "state"]
    plan = next(m for t, m in short_messages if t == "plan")
    assert v.status == "completed" and v.states_received == len(states) and not v.problems
    f = model.frame()
    assert f.mode == "live" and f.t == states[-1].t and f.robot == "chaser"
    assert np.allclose(f.state[ms.EE], states[-1].ee.position)
    assert f.target_model == "target" and np.allclose(f.target_position, [1.74, -0.485, -0.741])
    ov = model.overlays(f.t)
    assert np.allclose(ov.path, plan.path)
    assert np.allclose(ov.trace[-1], states[-1].ee.position)  # the trace ends at the probe
    assert np.allclose(ov.trace[0], states[0].ee.position)
    assert np.allclose(ov.base_start[:3], states[0].base.position)
    assert np.allclose(ov.trail[-1], states[-1].base.position)  # chaser: base frame = CoM
    pl = model.plots()
    assert pl.joints_deg.shape[1] == 6 and pl.t[-1] == states[-1].t
    assert np.allclose(pl.joints_deg[0], np.degrees(states[0].q))
    drift = math.degrees(quaternion_angle(states[0].base.quaternion, states[-1].base.quaternion))
    assert pl.drift_deg[-1, 3] == pytest.approx(drift, abs=1e-6) and drift > 0.5  # it drifted
    # Scrub back: pause, seek to mid-mission, the probe is where it was then.
    model.control("pause")
    model.control("seek", 10.0)
    f = model.frame()
    mid = min(states, key=lambda s: abs(s.t - 10.0) if s.t <= 10.0 else 1e9)
    assert f.mode == "paused" and f.t == 10.0
    assert np.allclose(f.state[ms.EE], mid.ee.position, atol=1e-3)
    assert model.overlays(f.t).trace.shape[0] < ov.trace.shape[0]
    clock.now += 100.0
    assert model.frame().t == 10.0  # paused holds
    model.control("speed", 2.0)
    model.control("play")
    clock.now += 1.0
    assert model.frame().t == pytest.approx(12.0)


def test_clearance_is_drawn_with_its_colour(short_messages):
    model = vm.ViewerModel()
    feed(model, [(t, m) for t, m in short_messages if t != "clearance"])  # ours instead
    state = next(m for t, m in short_messages if t == "state")

    def clearance(t: float, d: float) -> Clearance:
        pair = PairDistance(a="link5", b="target/bus", distance=d, point_a=[1.0, 0.0, 0.0],
                            point_b=[1.0, 0.0, -d])
        return Clearance(mission_id="paper-short", seq=state.seq, t=t, min_distance=d, closest=pair,
                         in_collision=d <= 0, below_margin=d < 0.05, closest_pairs=[pair])

    for t, d in ((1.0, 0.30), (2.0, 0.08), (3.0, 0.02)):
        model.ingest("paper-short", "clearance", encode(clearance(t, d)))
    model.control("pause")
    colours = {}
    for t in (1.5, 2.5, 3.5):
        model.control("seek", t)
        c = model.frame().clearance
        colours[t] = c[3]
        assert c[4] == ("link5", "target/bus")
    assert colours == {1.5: ms.GREEN, 2.5: ms.AMBER, 3.5: ms.RED}
    assert ms.clearance_colour(0.5, 0.05, True, False) == ms.RED


def test_memory_stays_flat_over_a_long_stream(chaser):
    """States keep coming (a long mission at a high rate): the history does not grow. The
    stream is 15 times the history's capacity (the ratio is what matters, not the size)."""
    model = vm.ViewerModel(capacity=512)
    spec = MissionSpec.model_validate({
        "id": "long", "initial": {"joints": [0.1] * 6},
        "trajectory": [{"type": "hold", "duration": 3600}]})
    model.ingest("long", "spec", encode(spec))
    template = RobotState(mission_id="long", seq=0, t=0.0, base={"position": [0, 0, 0]},
                          base_twist=[0.0] * 6, q=[0.1] * 6, dq=[0.0] * 6, ee={"position": [1, 0, 0]},
                          ee_ref={"position": [1, 0, 0]}, err_pos=0.0, err_rot=0.0, momentum=[0.0] * 6,
                          com=[0, 0, 0], sigma_min=0.3)
    sizes = []
    for i in range(7_500):
        model.ingest("long", "state", encode(template.model_copy(update={"seq": i, "t": i * 1e-3})))
        if i % 1250 == 1249:
            sizes.append(model.memory())
    assert len(set(sizes)) == 1, sizes
    v = model.missions["long"]
    assert v.states.count <= 512 and v.states.last[ms.T] == pytest.approx(7.499)


# ---- bad input: problems, never exceptions


def test_bad_streams_become_problems_not_crashes(short_messages):
    model = vm.ViewerModel()
    model.ingest("garbage", "state", b"not json at all")
    model.ingest("garbage", "state", b'{"mission_id": "garbage", "seq": 1}')
    assert "state" in model.missions["garbage"].problems
    assert "not a valid RobotState" in model.missions["garbage"].problems["state"].text
    assert model.missions["garbage"].problems["state"].count == 2

    spec = next(m for t, m in short_messages if t == "spec")
    alien = spec.model_copy(update={"id": "alien", "robot": "no-such-robot"})
    model.ingest("alien", "spec", encode(alien))
    states = [m for t, m in short_messages if t == "state"][:20]
    for s in states:
        model.ingest("alien", "state", encode(s.model_copy(update={"mission_id": "alien"})))
    alien_view = model.missions["alien"]
    assert "unknown robot 'no-such-robot'" in alien_view.problems["robot"].text
    assert alien_view.problems["state"].text.startswith("20 states not drawn")
    model.select("alien")
    assert model.frame().robot is None  # nothing drawn, nothing raised

    wrong = states[0].model_copy(update={"q": [0.0] * 4})
    model.ingest("paper-short", "spec", encode(spec))
    model.ingest("paper-short", "state", encode(wrong))
    assert "q has 4 values" in model.missions["paper-short"].problems["state"].text
    model.ingest("paper-short", "state", encode(states[0].model_copy(update={"mission_id": "other"})))
    assert "does not match" in model.missions["paper-short"].problems["state"].text
    model.ingest("paper-short", "state", encode(states[0].model_copy(update={"q": [math.nan] * 6})))
    assert "non-finite" in model.missions["paper-short"].problems["state"].text
    assert model.missions["paper-short"].states is None  # none of those was kept


def test_missions_are_bounded_and_the_newest_live_one_is_shown(short_messages):
    model = vm.ViewerModel(max_missions=3)
    spec = next(m for t, m in short_messages if t == "spec")
    for i in range(6):
        model.ingest(f"m{i}", "spec", encode(spec.model_copy(update={"id": f"m{i}"})))
        time.sleep(0.001)
    assert len(model.missions) == 3
    assert model.selected == "m0"  # still streaming: a new mission does not take over
    assert "m0" in model.missions  # nor is the shown one evicted


# ---- recordings


def test_recording_reads_back_what_the_bus_carried(tmp_path, short_messages):
    path = write_mcap(tmp_path / "paper-short.mcap", "paper-short", short_messages, prefix="lab/a")
    model = vm.ViewerModel()
    views = load_recording(model, path)
    assert views == ["paper-short (paper-short.mcap)"]
    v = model.missions[views[0]]
    states = [m for t, m in short_messages if t == "state"]
    assert v.states_received == len(states) and v.plan is not None and v.status == "completed"
    assert model.selected == views[0] and model.frame().mode == "playing"
    assert model.frame().t == pytest.approx(states[0].t, abs=0.5)  # a recording plays from its start


def test_truncated_and_bad_recordings(tmp_path, short_messages):
    path = write_mcap(tmp_path / "full.mcap", "paper-short", short_messages, chunk_size=16 * 1024)
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) * 2 // 3])  # the recorder was killed mid-mission
    model = vm.ViewerModel()
    load_recording(model, cut)
    v = model.missions["paper-short (cut.mcap)"]
    n = len([m for t, m in short_messages if t == "state"])
    assert n // 3 < v.states_received < n
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"this is not an mcap file" * 10)
    with pytest.raises(RecordingError):
        load_recording(model, bad)
    assert mission_topic("x/y/missions/m-1/state") == ("m-1", "state")
    assert mission_topic("/tf") is None


def test_an_upload_reads_like_the_file(tmp_path, short_messages):
    """The GUI's upload hands over bytes, `flyalong view` an open file: the same missions."""
    path = write_mcap(tmp_path / "full.mcap", "paper-short", short_messages, chunk_size=16 * 1024)
    data = path.read_bytes()
    with path.open("rb") as f:
        from_stream = list(read_messages(f))
    assert list(read_messages(data)) == from_stream == list(read_messages(path))
    model = vm.ViewerModel()
    assert load_recording(model, data[: len(data) * 2 // 3], name="up.mcap") == ["paper-short (up.mcap)"]
    assert 0 < model.missions["paper-short (up.mcap)"].states_received < len(from_stream)
    with pytest.raises(RecordingError):
        load_recording(model, b"\x89MCAP0\r\n" + bytes(100))  # an MCAP's start, then nothing


def test_robot_info_of_the_chaser():
    info = ms.default_robot_info("chaser", "probe")
    assert info.joints == 6 and info.base_lever == (0.0, 0.0, 0.0)
    assert load_robot("chaser").n == 6


def test_a_robot_unknown_here_by_name_is_taken_by_the_plans_digest(short_messages):
    """An upload on another host: the spec's name finds nothing here; the plan's digest does
    (this host's catalogue fetches it), and the robot's problem goes."""
    asked: list[tuple] = []

    def robots(name: str, ee_frame: str, digest: str = "") -> ms.RobotInfo:
        asked.append((name, digest))
        if not digest:
            raise ValueError(f"unknown robot {name!r}")
        return ms.default_robot_info("chaser", ee_frame)

    model = vm.ViewerModel(robots=robots)
    spec = next(p for t, p in short_messages if t == "spec")
    plan = next(p for t, p in short_messages if t == "plan")
    model.ingest("paper-short", "spec", encode(spec))
    view = model.missions["paper-short"]
    assert view.robot is None and "robot" in view.problems
    model.ingest("paper-short", "plan", encode(plan))
    assert view.robot is not None and view.robot.joints == 6 and "robot" not in view.problems
    assert asked[-1][1] == view.plan.robot_digest != ""
