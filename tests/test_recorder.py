"""The recorder's cores, in process: the MCAP layout and round trip, Foxglove channels, log
times, crash safety on disk, recover, the text log, the archive's lifecycle, I/O errors,
the listing and replay's loading and pacing. The bus and real processes: test_recorder_system."""

from __future__ import annotations

import csv
import json
import math
import os
import shutil
import struct
import threading
import time
from pathlib import Path

import numpy as np
import pinocchio as pin
import pydantic_core
import pytest
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.stream_reader import CRCValidationError
from zstandard import ZstdError

from services import native
from services.cli import main as flyalong
from services.messages import (
    TOPICS,
    Keys,
    MissionEvent,
    MissionSpec,
    MissionSummary,
    Plan,
    RobotState,
    encode,
    flat_json_schema,
    mission_event,
)
from services.recorder import (
    Recording,
    RecordingError,
    TextLog,
    csv_header,
    csv_row,
    open_recording,
    textlog,
)
from services.recorder.archive import Archive
from services.recorder.catalog import listing, table
from services.recorder.clock import LogClock, Outcome
from services.recorder.foxglove import (
    WORLD,
    FrameTree,
    ProbeTrace,
    TransformsEncoder,
    base_only_encoded,
    base_only_transforms,
)
from services.recorder.foxglove_channels import Attachment, ChannelMessage, FoxgloveChannels, Metadata
from services.recorder.reading import NotARecording, read_all, verify
from services.recorder.recover import recover
from services.recorder.replay import load, rewrite_id, run
from services.recorder.schemas import FOXGLOVE_CHANNELS, MODELS, foxglove_schema
from services.simulate import run_mission

from .conftest import short_paper
from .foxglove_decode import decode, foxglove_messages
from .system import small_disk_at

SceneUpdate = FOXGLOVE_CHANNELS["/scene/probe_trace"]


class Collect:
    """An observer beside the recording: what the pipeline emitted, as bytes, in order."""

    def __init__(self) -> None:
        self.messages: list[tuple[str, bytes]] = []

    def __call__(self, topic: str, message) -> None:
        self.messages.append((topic, encode(message)))


@pytest.fixture(scope="module")
def recorded(tmp_path_factory, paper_spec):
    """The short paper mission run once in process, recorded by `open_recording` (what
    `flyalong simulate` does), with every emitted message collected beside it."""
    spec = short_paper(paper_spec)
    path = tmp_path_factory.mktemp("rec") / f"{spec.id}.mcap"
    recording, seen = open_recording(path), Collect()
    try:
        result = run_mission(spec, observers=[recording, seen])
    finally:
        recording.close()
    assert result.summary.status == "completed"
    return spec, path, seen.messages


def bus_messages(path: Path):
    messages, _ = read_all(path)
    return [m for m in messages if not m.topic.startswith("/")]


# --- the layout and the round trip ----------------------------------------------------------

def test_every_message_is_in_the_file_in_order_with_its_schema(recorded):
    spec, path, seen = recorded
    keys = Keys()
    got = bus_messages(path)
    assert [(m.topic, m.data) for m in got] == [(keys.mission(spec.id, t), p) for t, p in seen]
    assert verify(path) == len(read_all(path)[0])  # every CRC checked, statistics agree
    with open(path, "rb") as f:
        summary = make_reader(f, validate_crcs=True).get_summary()
    by_topic = {c.topic: c for c in summary.channels.values()}
    for topic, model in MODELS.items():
        ch = by_topic[keys.mission(spec.id, topic)]
        schema = summary.schemas[ch.schema_id]
        assert ch.message_encoding == "json" and schema.encoding == "jsonschema"
        assert schema.name == model.__name__
        assert json.loads(schema.data) == flat_json_schema(model)
    for topic, message in FOXGLOVE_CHANNELS.items():
        schema = summary.schemas[by_topic[topic].schema_id]
        assert by_topic[topic].message_encoding == "protobuf"
        assert (schema.name, schema.encoding, schema.data) == foxglove_schema(message)
    assert [m.sequence for m in got if m.topic.endswith("/state")] == list(range(len(
        [t for t, _ in seen if t == "state"])))


def test_log_times_are_the_missions_own_and_never_go_back(recorded):
    spec, path, seen = recorded
    messages, _ = read_all(path)
    times = [m.log_time for m in messages]
    assert times == sorted(times)
    got = bus_messages(path)
    running = next(m for m in got if m.topic.endswith("/events")
                   and json.loads(m.data)["kind"] == "running")
    start = running.log_time
    assert start == round(json.loads(running.data)["wall_time"] * 1e9)
    for m in got:
        if m.topic.endswith(("/state", "/clearance")):
            assert m.log_time == start + round(json.loads(m.data)["t"] * 1e9)
    # The in-process mission runs faster than real time: its end event takes the last state's time.
    last_state = max(m.log_time for m in got if m.topic.endswith("/state"))
    assert got[-1].topic.endswith("/events") and got[-1].log_time == last_state


def test_the_file_reads_in_log_time_order_as_written(recorded):
    _, path, _ = recorded
    with open(path, "rb") as f:
        ordered = [(c.topic, m.data) for _, c, m in make_reader(f, validate_crcs=True).iter_messages()]
    assert ordered == [(m.topic, m.data) for m in read_all(path)[0]]


def test_robot_and_target_meshes_travel_with_the_file(recorded):
    """The robot's and the target's meshes are in the file (each GLB byte for byte), each
    attached to its link's /tf frame: nothing outside the file is needed to draw them."""
    spec, path, _ = recorded
    messages, info = read_all(path)
    models = Path(__file__).resolve().parents[1] / "models"
    urdf = models / "chaser" / "chaser.urdf"
    attached = {a.name: a for a in info.attachments}
    assert attached["chaser.urdf"].data == urdf.read_bytes()
    assert attached["chaser.urdf"].media_type == "application/xml"
    assert "target-target.urdf" in attached
    robot = info.meta("flyalong.robot")
    assert robot["joints"] == "joint1,joint2,joint3,joint4,joint5,joint6"
    assert robot["base_frame"] == "carrier"
    assert robot["scene_topic"] == "/scene/models" and robot["meshes_missing"] == ""
    [(_, scene)] = foxglove_messages(messages, info, "/scene/models")
    entities = {e.id: e for e in scene.entities}
    links = ["carrier", "link1", "link2", "link3", "link4", "link5", "end_detector"]
    assert sorted(entities) == sorted([f"chaser/{n}" for n in links] + ["target/target_bus"])
    [(_, tf)] = foxglove_messages(messages, info, "/tf")[:1]
    frames = {t.child_frame_id for t in tf.transforms}
    for name, e in entities.items():
        assert e.frame_locked and e.frame_id in frames
        [model] = e.models
        folder = models / ("target" if name.startswith("target/") else "chaser") / "meshes"
        assert model.media_type == "model/gltf-binary" and not model.url
        assert model.data == (folder / f"{e.frame_id.replace('target_bus', 'target')}.glb").read_bytes()
    assert b"file://" not in path.read_bytes()
    assert info.meta("flyalong.mission")["mission_id"] == spec.id
    assert info.meta("flyalong.result")["status"] == "completed"
    assert info.meta("flyalong.result")["verdict"] == "safe"


def test_result_metadata_counts_every_message_in_the_file(recorded):
    _, path, seen = recorded
    messages, info = read_all(path)
    result = info.meta("flyalong.result")
    assert int(result["messages"]) == len(messages)
    assert int(result["mission_messages"]) == len(seen) == len(bus_messages(path))
    for topic in FOXGLOVE_CHANNELS:
        assert int(result.get(f"messages.{topic}", "0")) == sum(m.topic == topic for m in messages)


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


def points_of(update) -> list[list[float]]:
    if not hasattr(update, "DESCRIPTOR"):  # a foxglove-sdk message: through its encoding
        update = decode(SceneUpdate, update.encode())
    [entity] = update.entities
    return [[p.x, p.y, p.z] for p in entity.lines[0].points]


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


# --- pure pieces ----------------------------------------------------------------------------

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
    from services import native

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


def test_log_clock():
    c = LogClock()
    assert c("spec", {}, 1_000) == 1_000
    # a state before the running event (recorder started late): start = receipt - t
    assert c("state", {"t": 0.5}, 2_000_000_000) == 2_000_000_000
    assert c.start_ns == 1_500_000_000
    assert c("state", {"t": 1.0}, 5) == 2_500_000_000  # its own time, not the receipt's
    assert c("events", {"kind": "running", "wall_time": 1.0, "sim_time": 0.0}, 7) == 2_500_000_000
    assert c.start_ns == 1_500_000_000  # a later running event does not move the start
    assert c("events", {"kind": "completed", "wall_time": 3.0}, 8) == 3_000_000_000
    assert c("state", {"t": "garbage"}, 3_100_000_000) == 3_100_000_000
    assert c("summary", None, 10) == 3_100_000_000  # never back


def test_outcome_is_the_first_terminal_event():
    """The outcome is decided once (by whoever ended the mission); what comes after it, a
    warning, another service's terminal event, changes nothing."""
    o = Outcome()
    o.see("events", {"kind": "warning", "reason": "io", "detail": "recorder: disk full"})
    assert (o.status, o.terminal) == ("", False)
    o.see("verdict", {"verdict": "safe"})
    assert o.verdict == "safe" and o.collision
    o.see("summary", {"status": "failed", "verdict": "collision",
                      "failure": {"reason": "collision", "detail": "a touches b"}})
    assert (o.status, o.verdict, o.reason, o.summary) == ("failed", "collision", "collision", True)
    o.see("events", {"kind": "failed", "reason": "collision", "detail": "a touches b",
                     "verdict": "collision"})
    o.see("events", {"kind": "failed", "reason": "service-lost", "verdict": "unchecked"})
    assert (o.status, o.verdict, o.reason, o.detail) == ("failed", "collision", "collision", "a touches b")
    assert o.metadata()["messages.events"] == "3"
    assert Outcome().metadata()["status"] == "unfinished"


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


def test_csv_row_of_the_parsed_json_is_csv_row_of_the_state(recorded):
    _, _, seen = recorded
    states = [p for t, p in seen if t == "state"]
    for p in states[::50]:
        assert csv_row(pydantic_core.from_json(p)) == csv_row(RobotState.model_validate_json(p))


def test_a_recording_is_the_same_whether_its_states_are_read_once_or_parsed(recorded, tmp_path,
                                                                           monkeypatch):
    """Recording.write reads a state's line once (textlog.compiled_record) where it can: every
    message of the file (bus and Foxglove, times and bytes) and the text log are the ones the
    parse of each payload gives."""
    spec, _, seen = recorded
    first_state = next(p for t, p in seen if t == "state")
    assert (textlog.compiled_record(first_state, spec.id) is not None) == native.available()

    def write(name: str) -> tuple[list, bytes]:
        rec = Recording(tmp_path / f"{name}.mcap", spec.id, text_log=tmp_path / f"{name}.csv",
                        clock=lambda: 0.0)  # no flush on time: the same batches both ways
        for i, (topic, payload) in enumerate(seen):
            rec.write(topic, payload, received_ns=1_700_000_000_000_000_000 + 1000 * i)
        rec.close()
        messages, _ = read_all(rec.path)
        return ([(m.topic, m.log_time, m.publish_time, m.data) for m in messages],
                (tmp_path / f"{name}.csv").read_bytes())

    once = write("once")
    monkeypatch.setattr(textlog, "_COMPILED", None)  # every payload parsed, every row from its dict
    parsed = write("parsed")
    assert len(once[0]) > len(seen) and once[1].count(b"\n") > 1000
    assert once == parsed


# --- crash safety, recover ------------------------------------------------------------------

def state_json(mission_id: str, seq: int, t: float) -> bytes:
    pose = {"position": [0.1 * seq, 0.2, 0.3], "quaternion": [0.0, 0.0, 0.0, 1.0]}
    return encode(RobotState.model_validate({
        "mission_id": mission_id, "seq": seq, "t": t, "base": pose, "base_twist": [0.0] * 6,
        "q": [0.1] * 6, "dq": [0.0] * 6, "ee": pose, "ee_ref": pose, "err_pos": 1e-9,
        "err_rot": 2e-9, "momentum": [0.0] * 6, "com": [0.0, 0.0, 0.0], "sigma_min": 0.5,
        "segment": "circle"}))


def write_states(rec: Recording, seqs: range, mission_id: str = "m", rate: float = 100.0) -> None:
    """States `seqs` (t = seq / rate) into `rec`, each as the bus delivers it."""
    for i in seqs:
        rec.write("state", state_json(mission_id, i, i / rate))


def summary(mission_id: str) -> MissionSummary:
    from services.simulate import failed_summary

    return failed_summary(mission_id, "internal", "test", 0.05).model_copy(
        update={"status": "completed", "failure": None})


def test_what_is_on_disk_after_a_flush_survives_a_kill(tmp_path):
    """The file as the OS has it (what a kill -9 leaves) holds every message written before
    the last flush, and `write` flushes on its own once `flush_interval` has passed."""
    clock = Clock()
    rec = Recording(tmp_path / "m.mcap", "m", flush_interval=0.2, clock=clock)
    write_states(rec, range(300))
    rec.flush()
    write_states(rec, range(300, 310))
    snapshot = tmp_path / "killed.mcap"
    shutil.copy(rec.path, snapshot)
    saved = recover(snapshot, tmp_path / "saved.mcap")
    states = [m for m in bus_messages(tmp_path / "saved.mcap") if m.topic.endswith("/state")]
    assert [m.data for m in states[:300]] == [state_json("m", i, i / 100) for i in range(300)]
    assert len(states) < 310 and not saved.was_complete
    clock.now = 0.19
    rec.write("state", state_json("m", 310, 3.1))  # not yet flush_interval after the flush
    shutil.copy(rec.path, snapshot)
    recover(snapshot, tmp_path / "saved.mcap")
    assert len([m for m in bus_messages(tmp_path / "saved.mcap") if m.topic.endswith("/state")]) < 311
    clock.now = 0.2
    rec.write("state", state_json("m", 311, 3.11))  # flush_interval after the flush: flushed
    shutil.copy(rec.path, snapshot)
    recover(snapshot, tmp_path / "saved.mcap")
    assert [m.data for m in bus_messages(tmp_path / "saved.mcap") if m.topic.endswith("/state")] \
        == [state_json("m", i, i / 100) for i in range(311)] + [state_json("m", 311, 3.11)]
    rec.close()


def test_recover_at_every_cut_gives_a_valid_prefix(tmp_path):
    rec = Recording(tmp_path / "full.mcap", "m", chunk_size=4096)
    for first in range(0, 200, 40):
        write_states(rec, range(first, first + 40))
        rec.flush()
    rec.close()
    original = [m.data for m in bus_messages(tmp_path / "full.mcap")]
    raw = (tmp_path / "full.mcap").read_bytes()
    counts = []
    for cut in range(0, len(raw), max(1, len(raw) // 97)):
        (tmp_path / "cut.mcap").write_bytes(raw[:cut])
        if cut < 8:
            with pytest.raises(NotARecording):
                recover(tmp_path / "cut.mcap", tmp_path / "out.mcap")
            continue
        result = recover(tmp_path / "cut.mcap", tmp_path / "out.mcap")
        got = [m.data for m in bus_messages(tmp_path / "out.mcap")]
        assert got == original[: len(got)]
        assert verify(tmp_path / "out.mcap") == result.messages
        counts.append(len(got))
    assert counts == sorted(counts) and counts[-1] == 200 and 0 in counts


def test_recover_skips_a_damaged_chunk_and_keeps_the_rest(tmp_path):
    rec = Recording(tmp_path / "m.mcap", "m", chunk_size=2048)
    write_states(rec, range(100))
    rec.close()
    raw = bytearray((tmp_path / "m.mcap").read_bytes())
    chunks, pos = [], 8
    while pos + 9 <= len(raw):
        opcode, length = struct.unpack_from("<BQ", raw, pos)
        if opcode == Opcode.CHUNK:
            chunks.append((pos, length))
        pos += 9 + length
    start, length = chunks[len(chunks) // 2]
    raw[start + 9 + length - 10] ^= 0xFF  # inside the compressed records of a middle chunk
    (tmp_path / "bad.mcap").write_bytes(bytes(raw))
    with pytest.raises((CRCValidationError, ZstdError)):
        verify(tmp_path / "bad.mcap")
    result = recover(tmp_path / "bad.mcap", tmp_path / "out.mcap")
    assert len(result.damaged) == 1 and "CHUNK" in result.damaged[0]
    seqs = [json.loads(m.data)["seq"] for m in bus_messages(tmp_path / "out.mcap")]
    assert 50 < len(seqs) < 100 and seqs == sorted(seqs) and seqs[0] == 0 and seqs[-1] == 99


# --- the text log ---------------------------------------------------------------------------

def test_csv_text_log_one_row_per_state_and_deleted_file_comes_back(tmp_path):
    rec = Recording(tmp_path / "m.mcap", "m", text_log=tmp_path / "m.csv", flush_interval=60)
    write_states(rec, range(150))
    rec.flush()
    (tmp_path / "m.csv").unlink()  # a user deletes it mid-mission
    write_states(rec, range(150, 230))
    rec.close()
    with open(tmp_path / "m.csv", newline="") as f:
        rows = list(csv.reader(f))
    assert rows[0] == csv_header(6)
    assert [int(r[-1]) for r in rows[1:]] == list(range(150, 230))
    assert rec.text_log is not None and rec.text_log.recreated == 1
    assert rows[1] == csv_row(RobotState.model_validate_json(state_json("m", 150, 1.5)))


def test_text_log_writes_within_max_delay(tmp_path):
    clock = Clock()
    log = TextLog(tmp_path / "s.csv", joints=6, batch=1000, max_delay=0.05, clock=clock)
    log.add(RobotState.model_validate_json(state_json("m", 0, 0.0)))
    clock.now = 0.049
    log.flush_if_due()
    assert not (tmp_path / "s.csv").exists()
    clock.now = 0.05
    log.flush_if_due()
    assert len((tmp_path / "s.csv").read_text().splitlines()) == 2


def test_tick_flushes_the_text_log_on_the_recordings_clock(tmp_path):
    clock = Clock()
    rec = Recording(tmp_path / "m.mcap", "m", text_log=tmp_path / "m.csv", flush_interval=1.0,
                    clock=clock)
    rec.write("state", state_json("m", 0, 0.0))
    clock.now = 0.99
    rec.tick()
    assert not (tmp_path / "m.csv").exists()
    clock.now = 1.0
    rec.tick()
    assert len((tmp_path / "m.csv").read_text().splitlines()) == 2
    rec.close()


# --- errors ---------------------------------------------------------------------------------

def test_unwritable_directory_is_a_clear_error(tmp_path):
    (tmp_path / "file").write_text("x")
    with pytest.raises(RecordingError, match=r"cannot create .*file/sub/m\.mcap: Not a directory"):
        Recording(tmp_path / "file" / "sub" / "m.mcap", "m")


def test_disk_full_is_a_clear_error(tmp_path):
    (tmp_path / "m.mcap").symlink_to("/dev/full")  # every write: ENOSPC
    with pytest.raises(RecordingError, match="No space left on device"):
        Recording(tmp_path / "m.mcap", "m")


# --- the archive: one recording per mission, and when it is finished ------------------------

class Clock:
    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def feed(archive: Archive, mission_id: str, topic: str, message) -> list:
    payload = message if isinstance(message, bytes) else encode(message)
    return archive.receive(Keys().mission(mission_id, topic), payload)


def event(mission_id: str, kind: str, **kw) -> MissionEvent:
    return mission_event(mission_id, kind, "test/1", **kw)


def test_archive_finishes_a_mission_after_its_end(tmp_path, paper_spec):
    clock = Clock()
    a = Archive(tmp_path, clock=clock)
    spec = short_paper(paper_spec)
    assert feed(a, spec.id, "spec", spec) == []
    feed(a, spec.id, "events", event(spec.id, "running"))
    for i in range(10):
        feed(a, spec.id, "state", state_json(spec.id, i, i / 50))
    feed(a, spec.id, "summary", summary(spec.id))
    feed(a, spec.id, "events", event(spec.id, "completed"))
    clock.now = 0.5
    a.tick()
    assert spec.id in a.open  # stragglers may still come
    clock.now = 1.1
    a.tick()
    assert spec.id not in a.open
    [done] = a.finished
    assert done.path.parent == tmp_path and done.path.name.startswith(f"{spec.id}-")
    assert verify(done.path) > 10
    assert len((done.path.with_suffix(".csv")).read_text().splitlines()) == 11
    # A new run of the same id: a new file.
    feed(a, spec.id, "spec", spec)
    assert a.open[spec.id].recording.path != done.path


def test_archive_waits_for_the_collision_verdict_then_gives_up(tmp_path):
    """A mission ended by another service (no summary: it carries the verdict otherwise) waits
    for the collision service's verdict, which then comes on its own topic, or gives up."""
    clock = Clock()
    a = Archive(tmp_path, clock=clock)
    lost = mission_event("m", "failed", "monitor/1", reason="service-lost", verdict="unchecked")
    feed(a, "m", "clearance", b'{"mission_id": "m", "t": 0.0}')
    feed(a, "m", "events", lost)
    clock.now = 5.0
    a.tick()
    assert "m" in a.open
    feed(a, "m", "verdict", b'{"verdict": "safe"}')
    clock.now = 6.1
    a.tick()
    assert "m" not in a.open and a.finished[-1].outcome.collision
    # No verdict ever (no collision service): finished `verdict_wait` after the end.
    feed(a, "n", "clearance", b'{"mission_id": "n", "t": 0.0}')
    feed(a, "n", "events", lost.model_copy(update={"mission_id": "n"}))
    clock.now = 6.1 + a.verdict_wait - 0.1
    a.tick()
    assert "n" in a.open
    clock.now = 6.1 + a.verdict_wait + 0.1
    a.tick()
    assert "n" not in a.open
    # A flown mission's summary carries the verdict: no wait beyond the linger.
    feed(a, "v", "clearance", b'{"mission_id": "v", "t": 0.0}')
    feed(a, "v", "summary", summary("v"))
    feed(a, "v", "events", event("v", "completed"))
    clock.now += a.linger + 0.1
    a.tick()
    assert "v" not in a.open


def test_archive_finishes_an_idle_mission_and_all_on_close(tmp_path):
    clock = Clock()
    a = Archive(tmp_path, clock=clock, idle=10.0)
    feed(a, "lonely", "state", state_json("lonely", 0, 0.0))
    feed(a, "other", "state", state_json("other", 0, 0.0))
    clock.now = 9.0
    feed(a, "other", "state", state_json("other", 1, 0.02))
    clock.now = 10.5
    a.tick()
    assert list(a.open) == ["other"]
    a.close_all()
    assert not a.open and all(verify(r.path) for r in a.finished)
    assert a.finished[0].outcome.metadata()["status"] == "unfinished"
    assert a.finished[0].outcome.metadata()["verdict"] == "unchecked"


def test_archive_reports_an_unwritable_directory_once_per_mission(tmp_path, paper_spec):
    (tmp_path / "file").write_text("x")
    a = Archive(tmp_path / "file" / "recordings", recorder="recorder/me")
    spec = short_paper(paper_spec).model_copy(update={"id": "m"})
    # The planner's event may arrive before the spec itself (another publisher): one report.
    [problem] = feed(a, "m", "events", event("m", "accepted"))
    assert problem.mission_id == "m" and "cannot create" in problem.detail
    assert "Not a directory" in problem.detail and str(tmp_path / "file" / "recordings") in problem.detail
    assert feed(a, "m", "spec", spec) == []
    own = MissionEvent(mission_id="m", kind="failed", service="recorder/me", wall_time=1.0,
                       reason="io", detail=problem.detail)
    assert feed(a, "m", "events", own) == []  # its own failure ends nothing
    for i in range(5):
        assert feed(a, "m", "state", state_json("m", i, i / 50)) == []  # counted, not reported again
    assert feed(a, "m", "spec", spec) == []
    assert a.lost["m"].count == 9
    # The mission ends; the same id submitted again is tried (and reported) again.
    assert feed(a, "m", "events", event("m", "completed")) == []
    assert len(feed(a, "m", "spec", spec)) == 1


def test_a_late_spec_joins_its_run_and_a_new_run_gets_a_new_file(tmp_path, paper_spec):
    a = Archive(tmp_path)
    spec = short_paper(paper_spec).model_copy(update={"id": "m"})
    other = MissionEvent(mission_id="m", kind="failed", service="recorder/other", wall_time=1.0,
                         reason="io", detail="disk full there")
    feed(a, "m", "events", other)  # another recorder's failure, before the spec arrives
    feed(a, "m", "spec", spec)
    first = a.open["m"].recording
    feed(a, "m", "state", state_json("m", 0, 0.0))
    feed(a, "m", "events", event("m", "completed"))
    feed(a, "m", "spec", spec)  # after this run had its spec and ended: a new run
    assert a.open["m"].recording is not first
    assert [m.topic.rsplit("/", 1)[1] for m in bus_messages(first.path)] == [
        "events", "spec", "state", "events"]


@pytest.fixture
def small_disk(tmp_path):
    """A 256 KiB disk: synthetic states without meshes fill it partway."""
    with small_disk_at(tmp_path / "small", "256k") as where:
        yield where


@pytest.mark.system  # mounts a small tmpfs (`mount`, a process)
def test_archive_reports_a_disk_full_mid_mission_and_goes_on(tmp_path, small_disk):
    class Split(Archive):  # one mission on the small disk, the other on the big one
        def path_for(self, mission_id: str) -> Path:
            return (small_disk if mission_id == "doomed" else tmp_path) / f"{mission_id}.mcap"

    a = Split(tmp_path)
    problems = []
    for i in range(1500):
        problems += feed(a, "doomed", "state", state_json("doomed", i, i / 50))
        problems += feed(a, "fine", "state", state_json("fine", i, i / 50))
        if i % 100 == 0:
            problems += a.tick()
    [p] = problems
    assert p.mission_id == "doomed" and "No space left on device" in p.detail
    assert "flyalong recover" in p.detail and a.lost["doomed"].count > 1
    a.close_all()
    assert sum(m.topic.endswith("/state") for m in bus_messages(tmp_path / "fine.mcap")) == 1500
    saved = recover(small_disk / "doomed.mcap", tmp_path / "doomed.mcap")
    assert 0 < saved.messages


# --- listing, replay, the CLI ---------------------------------------------------------------

def test_recordings_lists_finished_and_cut_files(recorded, tmp_path, capsys):
    spec, path, _ = recorded
    shutil.copy(path, tmp_path / "a.mcap")
    (tmp_path / "b.mcap").write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    (tmp_path / "c.mcap").write_text("not mcap")
    (tmp_path / "d.mcap").write_bytes(b"")
    entries = {e.path.name: e for e in listing(tmp_path)}
    assert entries["d.mcap"].state.startswith("unreadable")
    assert entries["a.mcap"].status == "completed" and entries["a.mcap"].state == "ok"
    assert entries["a.mcap"].mission_id == spec.id
    assert entries["a.mcap"].messages == verify(path)
    assert entries["b.mcap"].state == "truncated" and entries["b.mcap"].mission_id == spec.id
    assert entries["c.mcap"].state.startswith("unreadable")
    assert flyalong(["recordings", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "completed" in out and "[truncated]" in out and "a.mcap" in out
    assert len(table(list(entries.values()), tmp_path)) == 5
    assert flyalong(["recordings", str(tmp_path / "nowhere")]) == 2
    assert "flyalong: error: recordings:" in capsys.readouterr().err


def test_cli_recover_in_place_keeps_the_original(recorded, tmp_path, capsys):
    _, path, _ = recorded
    raw = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(raw[: len(raw) * 2 // 3])
    assert flyalong(["recover", str(cut)]) == 0
    out = capsys.readouterr().out
    n = int(out.split("recovered ")[1].split()[0])
    assert 0 < n == verify(cut)
    assert (tmp_path / "cut.mcap.damaged").read_bytes() == raw[: len(raw) * 2 // 3]
    assert flyalong(["recover", str(cut)]) == 0
    assert "nothing to recover" in capsys.readouterr().out
    assert flyalong(["recover", str(tmp_path / "missing.mcap")]) == 2
    (tmp_path / "x.mcap").write_text("hello")
    assert flyalong(["recover", str(tmp_path / "x.mcap"), "-o", str(tmp_path / "y.mcap")]) == 2
    assert "not an MCAP file" in capsys.readouterr().err


def test_replay_loads_mission_channels_and_rewrites_the_id(recorded):
    spec, path, seen = recorded
    loaded = load(path, "other-prefix")
    assert [(i.key, i.payload) for i in loaded.items] == [
        (Keys("other-prefix").mission(spec.id, t), p) for t, p in seen]
    offsets = [i.offset_ns for i in loaded.items]
    assert offsets[0] == 0 and offsets == sorted(offsets)
    renamed = load(path, new_id="again", skip={"spec", "plan"})
    assert renamed.skipped == {"spec": 1, "plan": 1}
    assert {i.key.split("/")[2] for i in renamed.items} == {"again"}
    first_state = next(i for i in renamed.items if i.key.endswith("/state"))
    original = RobotState.model_validate_json(next(p for t, p in seen if t == "state"))
    assert first_state.payload == encode(original.model_copy(update={"mission_id": "again"}))
    assert MissionSpec.model_validate_json(rewrite_id("spec", encode(spec), "again")).id == "again"
    # Put aside (a planner or kinematics is live): on the replay keys, in their place in time.
    beside = load(path, new_id="again", aside={"spec", "plan"})
    assert beside.aside == {"spec": 1, "plan": 1} and not beside.skipped
    assert [i.key for i in beside.items if "/replays/" in i.key] == [
        Keys().replay("again", "spec"), Keys().replay("again", "plan")]
    assert [i.offset_ns for i in beside.items] == [i.offset_ns for i in load(path, new_id="again").items]
    assert MissionSpec.model_validate_json(beside.items[0].payload).id == "again"
    with pytest.raises(ValueError, match="not a mission id"):
        load(path, new_id="Bad Id")
    assert set(MODELS) == set(TOPICS)


def test_replay_paces_on_log_time():
    from services.recorder.replay import Item

    items = [Item(int(k * 0.1e9), "k", bytes([k])) for k in range(6)]
    sent: list[tuple[float, bytes]] = []
    started = time.monotonic()
    assert run(items, lambda _k, p: sent.append((time.monotonic() - started, p)), speed=2.0) == 6
    for (at, _), item in zip(sent, items, strict=True):
        assert at >= item.offset_ns / 1e9 / 2.0 - 1e-3
    assert sent[-1][0] < 0.25 + 0.2
    sent.clear()
    assert run(items, lambda _k, p: sent.append((0.0, p)), speed=math.inf) == 6
    stop = threading.Event()
    stop.set()
    assert run(items, lambda _k, p: None, stop=stop) == 0


def test_simulate_writes_the_recording(tmp_path, paper_spec):
    from services.simulate import simulate_to

    spec = short_paper(paper_spec)
    simulate_to(spec, tmp_path, plots=False)
    assert verify(tmp_path / f"{spec.id}.mcap") > 0
    assert os.path.getsize(tmp_path / "states.csv") > 0
