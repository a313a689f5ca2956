"""The recording's Foxglove channels: /tf (every link's pose, its rate, its bytes written without
the SDK and by the compiled encoder), the planned path and the probe's trace, every message
whole in its channel's schema, a clock past what Foxglove's stamps hold, and FoxgloveChannels
alone deriving what the file holds."""

from __future__ import annotations

import csv

import numpy as np
import pinocchio as pin
import pydantic_core
import pytest

from services import native
from services.messages import (
    MissionSpec,
    Plan,
    RobotState,
    encode,
    mission_event,
)
from services.recorder import (
    Recording,
)
from services.recorder.foxglove import (
    WORLD,
    FrameTree,
    ProbeTrace,
    TransformsEncoder,
    base_only_encoded,
    base_only_transforms,
)
from services.recorder.foxglove_channels import Attachment, ChannelMessage, FoxgloveChannels, Metadata
from services.recorder.reading import read_all
from tests.support.foxglove_decode import decode, foxglove_messages
from tests.support.missions import short_paper
from tests.support.recorder import (
    SceneUpdate,
    points_of,
    summary,
    write_states,
)


def test_transforms_give_every_links_pose(recorded, chaser):
    """Composing /tf from the world down gives Pinocchio's pose of every link of that state."""
    _, path, _ = recorded
    messages, _ = read_all(path)
    states = [m for m in messages if m.topic.endswith("/state")]
    _, info = read_all(path)
    tfs = dict(foxglove_messages(messages, info, "/tf"))
    model, data = chaser.model, chaser.model.createData()
    for state in states[:: max(1, len(states) // 7)]:
        s = RobotState.model_validate_json(state.data)
        tree = {t.child_frame_id: t for t in tfs[state.log_time].transforms}
        assert all((t.timestamp.seconds, t.timestamp.nanos) == divmod(state.log_time, 10**9)
                   for t in tree.values())
        pin.framesForwardKinematics(model, data, np.array([*s.base.position, *s.base.quaternion, *s.q]))
        for frame_id, frame in enumerate(model.frames):
            if frame.type != pin.FrameType.BODY:
                continue
            pose, name = pin.SE3.Identity(), frame.name
            while name != WORLD:
                t = tree[name]
                tr, r = t.translation, t.rotation
                pose = pin.XYZQUATToSE3(np.array([tr.x, tr.y, tr.z, r.x, r.y, r.z, r.w])) * pose
                name = t.parent_frame_id
            assert np.allclose(pose.homogeneous, data.oMf[frame_id].homogeneous, atol=1e-12), frame.name


def test_planned_path_and_probe_trace(recorded):
    """The plan's path as one line; the probe's trace as two lines that meet, the whole trace
    (about once a simulated second) and its head (with every transform), never a one-point
    line, ending on the last state."""
    _, path, seen = recorded
    messages, info = read_all(path)
    plan = Plan.model_validate_json(next(p for t, p in seen if t == "plan"))
    [(_, planned)] = foxglove_messages(messages, info, "/scene/planned_path")
    assert points_of(planned) == plan.path
    traces = foxglove_messages(messages, info, "/scene/probe_trace")
    heads = foxglove_messages(messages, info, "/scene/probe_trace_head")
    states = [RobotState.model_validate_json(p) for t, p in seen if t == "state"]
    assert len(traces) >= int(states[-1].t)  # about once a simulated second, and the last one
    assert len(heads) >= len(foxglove_messages(messages, info, "/tf")) - len(traces) - 1
    assert all(len(points_of(u)) >= 2 for _, u in traces + heads)
    assert points_of(traces[-1][1])[-1] == states[-1].ee.position
    # Each head starts where the whole trace written before it ended: one continuous line.
    end = None
    for m in messages:
        if m.topic == "/scene/probe_trace":
            end = points_of(decode(SceneUpdate, m.data))[-1]
        elif m.topic == "/scene/probe_trace_head":
            assert points_of(decode(SceneUpdate, m.data))[0] == end
    positions = {tuple(s.ee.position) for s in states}
    assert all(tuple(p) in positions for _, h in heads for p in points_of(h))


def test_every_foxglove_message_decodes_with_its_channels_schema(recorded):
    """Every message of a Foxglove channel is a whole message of the SDK's schema (the node
    test validates them against the official JSON schemas too)."""
    _, path, _ = recorded
    messages, info = read_all(path)
    for m in messages:
        ch = info.channels[m.channel_id]
        if ch.topic.startswith("/"):
            decoded = decode(info.schemas[ch.schema_id], m.data)
            assert type(decoded).DESCRIPTOR.full_name == info.schemas[ch.schema_id].name
            assert decoded.ByteSize() == len(m.data), ch.topic  # nothing unknown, nothing lost


def test_tf_rate_is_capped_for_fast_missions(paper_spec, tmp_path):
    """At 1 kHz states, transforms for Foxglove at 100 Hz of simulated time; every state kept."""
    spec = MissionSpec.model_validate({**short_paper(paper_spec).model_dump(exclude_none=True),
                                       "state_rate_hz": 500.0})
    rec = Recording(tmp_path / "fast.mcap", spec.id)
    rec.write("spec", encode(spec))
    write_states(rec, range(500), spec.id, rate=500)
    rec.write("summary", encode(summary(spec.id)))
    rec.close()
    messages, _ = read_all(tmp_path / "fast.mcap")
    assert sum(m.topic.endswith("/state") for m in messages) == 500
    tf = [m for m in messages if m.topic == "/tf"]
    assert len(tf) == 101  # t = 0, 0.01, ..., 0.99 and the last state at the summary
    assert tf[-1].log_time == max(m.log_time for m in messages if m.topic.endswith("/state"))
    # The probe's trace is drawn from the same states (the probe at x = 0.1 seq), and the last.
    drawn = {0.1 * i for i in range(0, 500, 5)} | {0.1 * 499}
    lines = {topic: [points_of(decode(SceneUpdate, m.data)) for m in messages if m.topic == topic]
             for topic in ("/scene/probe_trace", "/scene/probe_trace_head")}
    assert len(lines["/scene/probe_trace_head"]) >= 90
    assert {p[0] for pts in lines.values() for line in pts for p in line} <= drawn
    assert lines["/scene/probe_trace"][-1][-1][0] == 0.1 * 499
    every = Recording(tmp_path / "every.mcap", spec.id, foxglove_rate_hz=None)
    write_states(every, range(50), spec.id, rate=500)
    every.close()
    assert sum(m.topic == "/tf" for m in read_all(tmp_path / "every.mcap")[0]) == 50


def test_a_clock_past_what_foxglove_stamps_hold_loses_only_the_foxglove_records(paper_spec,
                                                                               tmp_path):
    """A running event with a wall time past 2106 (a bad clock, a bad client): a Foxglove
    stamp's seconds are 32-bit, MCAP's log times are not. Every state is recorded, with its
    CSV row; only the transforms and the trace are left out."""
    spec = short_paper(paper_spec)
    rec = Recording(tmp_path / "late.mcap", spec.id, text_log=tmp_path / "late.csv")
    rec.write("spec", encode(spec))
    late = mission_event(spec.id, "running", "test/1", sim_time=0.0).model_copy(
        update={"wall_time": 2.0**32 + 1.0})
    rec.write("events", encode(late))
    write_states(rec, range(20), spec.id)
    rec.close()
    messages, _ = read_all(tmp_path / "late.mcap")
    states = [m for m in messages if m.topic.endswith("/state")]
    assert len(states) == 20 and states[0].log_time >= 2**32 * 10**9
    assert not [m for m in messages if m.topic in ("/tf", "/scene/probe_trace_head")]
    assert len(list(csv.reader((tmp_path / "late.csv").open()))) == 1 + 20


def test_foxglove_channels_alone_derive_what_the_file_holds(recorded):
    """Fed the recording's mission messages at their log and receipt times, FoxgloveChannels
    yields exactly the file's Foxglove messages, attachments and robot metadata, in order."""
    _, path, _ = recorded
    messages, info = read_all(path)
    fox = FoxgloveChannels()
    derived = []
    for m in messages:
        if not m.topic.startswith("/"):
            derived += fox.feed(m.topic.rsplit("/", 1)[1], pydantic_core.from_json(m.data),
                                m.log_time, m.publish_time)
    assert list(fox.end(messages[-1].log_time, 0)) == []  # the summary ended the stream
    assert [(r.channel, r.log_ns, r.data, r.publish_ns)
            for r in derived if isinstance(r, ChannelMessage)] == \
        [(m.topic, m.log_time, m.data, m.publish_time) for m in messages if m.topic.startswith("/")]
    assert [(a.name, a.media_type, a.data, a.create_ns, a.log_ns)
            for a in derived if isinstance(a, Attachment)] == \
        [(a.name, a.media_type, a.data, a.create_time, a.log_time) for a in info.attachments]
    [robot] = [r for r in derived if isinstance(r, Metadata)]
    assert robot.name == "flyalong.robot" and robot.values == info.meta("flyalong.robot")


def test_frame_tree_names_the_urdf_links(chaser):
    tree = FrameTree(chaser)
    assert tree.base == "carrier"
    assert [(m.parent, m.child) for m in tree.moving] == [
        ("carrier", "link1"), ("link1", "link2"), ("link2", "link3"), ("link3", "link4"),
        ("link4", "link5"), ("link5", "end_detector")]
    assert [(p, c) for p, c, _ in tree.fixed] == [("end_detector", "probe")]


def test_transforms_written_without_the_sdk_are_the_sdks_bytes(recorded, chaser):
    """The /tf payloads are encoded by hand (foxglove.TransformsEncoder): the same bytes as
    foxglove-sdk's FrameTransforms.encode(), for every state, for the base-only tree, and for
    the values protobuf leaves out (zeros, -0.0, empty names) or must keep (nan)."""
    from foxglove.messages import FrameTransform, FrameTransforms, Quaternion, Timestamp, Vector3

    _, _, messages = recorded
    tree = FrameTree(chaser, [("world", "target_bus", [1.0, 0.0, -0.0, 0.0, 0.0, 0.0, 1.0])])
    states = [pydantic_core.from_json(p) for t, p in messages if t == "state"]
    for i, s in enumerate(states):
        ns = 1_700_000_000_000_000_000 + 1_000_003 * i
        assert tree.encoded(s, ns) == tree.transforms(s, ns).encode()
        assert base_only_encoded(s, ns) == base_only_transforms(s, ns).encode()
    rng = np.random.default_rng(5)
    specials = [0.0, -0.0, float("nan"), float("inf"), 5e-324, 1.0]
    encoder = TransformsEncoder()
    with pytest.raises(OverflowError):
        encoder.encode(2**32 * 10**9, [])
    with pytest.raises(OverflowError):
        Timestamp(sec=2**32, nsec=0)
    for ns in (0, 5, 1_000_000_000, 2**32 * 10**9 - 1):
        frames = [(p, c, [float(rng.choice(specials)) if rng.random() < 0.4 else float(rng.normal())
                          for _ in range(7)])
                  for p, c in (("", ""), ("a", ""), ("", "b"), ("world", "x" * 200))] * 3
        sec, nsec = divmod(ns, 1_000_000_000)
        sdk = FrameTransforms(transforms=[
            FrameTransform(timestamp=Timestamp(sec=sec, nsec=nsec), parent_frame_id=p, child_frame_id=c,
                           translation=Vector3(x=v[0], y=v[1], z=v[2]),
                           rotation=Quaternion(x=v[3], y=v[4], z=v[5], w=v[6])) for p, c, v in frames])
        assert encoder.encode(ns, frames) == sdk.encode()


def test_the_compiled_tf_is_the_python_trees_bytes(recorded, chaser):
    """FrameTree's compiled /tf (native FrameTf) against its Python path: every state of a
    mission, random configurations, a base at zeros, -0.0 and nan, the stamp's ends."""

    assert native.FrameTf is not None, native.missing()  # built by `make install`
    _, _, messages = recorded
    tree = FrameTree(chaser, [("world", "target_bus", [1.0, 0.0, -0.0, 0.0, 0.0, 0.0, 1.0])])
    assert (tree._native is not None) == native.available()  # used unless FLYALONG_CORE=python
    compiled = native.FrameTf(chaser.model, [(mv.joint, mv.left, mv.right,
                                              tree._encoder._pair(mv.parent, mv.child))
                                             for mv in tree.moving],
                              tree._encoder._pair("world", tree.base), tree._fixed_rests)

    def both(s: dict, ns: int) -> tuple[bytes, bytes]:
        q = np.array([*s["base"]["position"], *s["base"]["quaternion"], *s["q"]], dtype=float)
        return compiled.encode(q, q[:7], ns), tree.python_encoded(s, ns)

    states = [pydantic_core.from_json(p) for t, p in messages if t == "state"]
    for i, s in enumerate(states):
        a, b = both(s, 1_700_000_000_000_000_000 + 1_000_003 * i)
        assert a == b, i
    rng = np.random.default_rng(11)
    specials = [0.0, -0.0, float("nan"), 1.0]
    for ns in (0, 5, 1_000_000_000, 2**32 * 10**9 - 1, *rng.integers(0, 2**32 * 10**9, 200).tolist()):
        q = pin.randomConfiguration(chaser.model)
        base = [float(rng.choice(specials)) if rng.random() < 0.3 else v for v in q[:7]]
        s = {"base": {"position": base[:3], "quaternion": base[3:]}, "q": q[7:].tolist()}
        a, b = both(s, int(ns))
        assert a == b, (ns, base)
    q = np.array([0.0] * 7 + [0.0] * (chaser.model.nq - 7))
    with pytest.raises(OverflowError, match="32-bit"):
        compiled.encode(q, q[:7], 2**32 * 10**9)
    with pytest.raises(ValueError, match="nq"):
        compiled.encode(q[:-1], q[:7], 0)


def test_probe_trace_stays_bounded_and_whole():
    trace = ProbeTrace(cap=50, interval=0.01, period=1.0, head_cap=2000)
    updates = 0
    for i in range(10_001):
        t = i / 1000
        if trace.add(t, [t, 0.0, 0.0]):
            updates += 1
            pts = points_of(trace.update(0))
            assert 2 <= len(pts) <= 51 and pts[-1][0] == t and pts[0][0] == 0.0
        head = trace.head(0)
        if head is not None:
            hx = [p[0] for p in points_of(head)]
            assert hx[-1] == t and len(hx) <= 1001 and hx == sorted(hx)
    assert updates == 10  # t = 0.001 (the first with two points), 1.001, ..., 9.001
    xs = [p[0] for p in points_of(trace.update(0))]
    assert xs == sorted(xs) and xs[-1] == 10.0 and len(xs) <= 51
    # Every state drawn at 1 kHz: the head stays short, the whole trace comes sooner.
    fast = ProbeTrace(head_cap=200)
    for i in range(5000):
        if fast.add(i / 1000, [i / 1000, 0.0, 0.0]):
            fast.update(0)
        head = fast.head(0)
        assert head is None or len(points_of(head)) <= 200
