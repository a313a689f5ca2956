"""Replay (services.recorder.replay): a recording's mission channels loaded, its id rewritten,
channels skipped or put aside, and the messages paced on their log time."""

from __future__ import annotations

import math
import threading
import time

import pytest

from services.messages import (
    TOPICS,
    Keys,
    MissionSpec,
    RobotState,
    encode,
)
from services.recorder.replay import load, rewrite_id, run
from services.recorder.schemas import MODELS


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
