"""The recording file (services.recorder.Recording), in process: every message in it in order
with its schema, the mission's own log times, the robot's and the target's meshes and the
result's metadata inside it, `flyalong simulate` writing it, and the clear errors when it cannot
be written. Its Foxglove channels: test_foxglove_channels; the bus and real processes:
test_recorder_system."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest
from mcap.reader import make_reader

from services.messages import (
    Keys,
    flat_json_schema,
)
from services.recorder import (
    Recording,
    RecordingError,
)
from services.recorder.reading import read_all, verify
from services.recorder.schemas import FOXGLOVE_CHANNELS, MODELS, foxglove_schema
from tests.support.foxglove_decode import foxglove_messages
from tests.support.missions import short_paper
from tests.support.recorder import (
    bus_messages,
)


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
    models = Path(__file__).resolve().parents[3] / "models"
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


def test_unwritable_directory_is_a_clear_error(tmp_path):
    (tmp_path / "file").write_text("x")
    with pytest.raises(RecordingError, match=r"cannot create .*file/sub/m\.mcap: Not a directory"):
        Recording(tmp_path / "file" / "sub" / "m.mcap", "m")


def test_disk_full_is_a_clear_error(tmp_path):
    (tmp_path / "m.mcap").symlink_to("/dev/full")  # every write: ENOSPC
    with pytest.raises(RecordingError, match="No space left on device"):
        Recording(tmp_path / "m.mcap", "m")


def test_simulate_writes_the_recording(tmp_path, paper_spec):
    from services.simulate import simulate_to

    spec = short_paper(paper_spec)
    simulate_to(spec, tmp_path, plots=False)
    assert verify(tmp_path / f"{spec.id}.mcap") > 0
    assert os.path.getsize(tmp_path / "states.csv") > 0
