"""No payload crashes a service: every decode path of every service, fed any bytes, any JSON,
deep nesting, huge strings and arrays, wrong types, NaN and inf, and messages that are valid
but extreme, answers with its own error (or a problem noted), never an exception of its own.
The live version of this (a running system fuzzed on every key) is tests/system/test_fuzz_live.py."""

from __future__ import annotations

import json
import math
import time

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from services.bus import Received
from services.kinematics.gate import ClearanceGate
from services.kinematics.mailbox import Mailboxes
from services.messages import (
    TOPIC_MODELS,
    DecodeError,
    Keys,
    MissionError,
    MissionFileError,
    MissionSpec,
    RobotState,
    VerdictQuery,
    decode,
    messages_of,
)
from services.planner import plan_mission
from services.planner.service import decode_spec
from services.recorder.archive import Archive
from services.recorder.clock import LogClock, Outcome
from services.viewer.model import ViewerModel
from tests.support.missions import short_paper

SETTINGS = settings(max_examples=60, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
KEYS = Keys("fuzz")
# A state to gate (the fuzzed Clearances are for it)
STATE = RobotState(mission_id="m", seq=0, t=0.0, base={"position": [0, 0, 0]}, base_twist=[0.0] * 6,
                   q=[0.0], dq=[0.0], ee={"position": [0, 0, 0]}, ee_ref={"position": [0, 0, 0]},
                   err_pos=0.0, err_rot=0.0, momentum=[0.0] * 6, com=[0, 0, 0], sigma_min=1.0)
TOPICS = list(TOPIC_MODELS)

json_values = st.recursive(
    st.none() | st.booleans() | st.integers(-2**70, 2**70)
    | st.floats(allow_nan=True, allow_infinity=True) | st.text(max_size=50),
    lambda inner: st.lists(inner, max_size=8) | st.dictionaries(st.text(max_size=12), inner, max_size=8),
    max_leaves=40)


def as_json(value) -> bytes:
    return json.dumps(value, allow_nan=True).encode()


@st.composite
def payloads(draw) -> bytes:
    """Any bytes; any JSON; JSON shaped like a message with some fields wrong; monsters."""
    kind = draw(st.sampled_from(["bytes", "json", "message", "deep", "huge"]))
    if kind == "bytes":
        return draw(st.binary(max_size=300))
    if kind == "json":
        return as_json(draw(json_values))
    if kind == "deep":
        n = draw(st.integers(1000, 20_000))
        return b"[" * n + b"]" * n if draw(st.booleans()) else b'{"a":' * n + b"1" + b"}" * n
    if kind == "huge":
        return as_json({"mission_id": "m", "q": [1.0] * draw(st.integers(10_000, 50_000)),
                        "detail": "x" * draw(st.integers(0, 200_000))})
    fields = {name: draw(json_values) for name in draw(st.lists(st.sampled_from(
        ["mission_id", "id", "seq", "t", "kind", "service", "wall_time", "q", "dq", "base", "ee",
         "verdict", "status", "states", "trajectory", "initial", "closest", "in_collision"]),
        max_size=10, unique=True))}
    fields.setdefault("mission_id", draw(st.sampled_from(["m", "M/x", "", "a" * 200])))
    return as_json(fields)


@SETTINGS
@given(payloads(), st.sampled_from(TOPICS))
def test_the_codec_raises_only_its_own_error(payload, topic):
    try:
        decode(TOPIC_MODELS[topic], payload)
    except DecodeError:
        pass


@SETTINGS
@given(payloads())
def test_the_planner_reads_any_spec_payload_as_a_named_error(payload):
    try:
        decode_spec(payload, "m")
    except MissionFileError as err:
        assert str(err).startswith("spec on missions/m: ")


@SETTINGS
@given(payloads(), st.sampled_from(TOPICS), st.sampled_from(["m", "other", "BAD ID"]))
def test_the_kinematics_mailboxes_take_anything(payload, topic, mission):
    mail = Mailboxes(KEYS)
    box = mail.open_for("m")
    mail.put(Received(f"fuzz/missions/{mission}/{topic}", payload))
    mail.put(Received(f"fuzz/gate/{mission}/clearance", payload))
    gate = ClearanceGate(box, lambda: False)  # open: takes what came, waits for nothing
    checked = gate.result([STATE])  # a bad Clearance is dropped, not raised
    assert all(c.mission_id for c in checked.clearances)


@SETTINGS
@given(payloads())
def test_the_collision_service_reads_any_verdict_query(payload):
    try:
        decode(VerdictQuery, payload)
    except DecodeError:
        pass


@SETTINGS
@given(st.lists(st.tuples(st.sampled_from(TOPICS), payloads()), min_size=1, max_size=6))
def test_the_recorder_records_anything_and_finishes(tmp_path_factory, messages):
    folder = tmp_path_factory.mktemp("rec")
    now = [0.0]
    a = Archive(folder, prefix="fuzz", clock=lambda: now[0])
    for topic, payload in messages:
        assert a.receive(f"fuzz/missions/m/{topic}", payload) == []
    now[0] = 1e6
    assert a.tick() == [] and not a.open
    # Every one kept, bad or not: a state or clearance payload is one message a line.
    assert sum(r.messages for r in a.finished) == sum(
        len(messages_of(t, p)) for t, p in messages)


@SETTINGS
@given(st.lists(st.tuples(st.sampled_from(TOPICS), payloads()), min_size=1, max_size=6))
def test_the_viewer_model_takes_anything(messages):
    model = ViewerModel(robots=lambda name, ee: (_ for _ in ()).throw(ValueError("no robots here")))
    for topic, payload in messages:
        model.ingest("m", topic, payload)
    model.frame()
    model.overlays(0.0)
    model.plots()


clock_fields = st.dictionaries(
    st.sampled_from(["t", "wall_time", "sim_time", "kind", "verdict", "status", "failure", "reason"]),
    json_values | st.sampled_from([1e308, -1e308, 1e20, -1.0, "running", "completed"]), max_size=6)


@SETTINGS
@given(st.lists(st.tuples(st.sampled_from(TOPICS), json_values | clock_fields), max_size=8))
def test_the_outcome_and_log_clock_read_any_parsed_message(messages):
    outcome, clock = Outcome(), LogClock()
    for topic, value in messages:
        message = value if isinstance(value, dict) else None
        outcome.see(topic, message)
        assert 0 <= clock(topic, message, 1_000_000_000) < 2**63
    outcome.metadata()
    assert outcome.gap == "" or outcome.gap.startswith("no states before")


extreme = st.floats(min_value=1e-9, max_value=1e12, allow_nan=False, allow_infinity=False)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(radius=extreme, duration=extreme, turns=extreme, x=st.floats(-1e9, 1e9), rate=st.floats(0.5, 1e5))
def test_valid_but_extreme_missions_fail_by_name_never_by_accident(paper_spec, radius, duration,
                                                                   turns, x, rate):
    data = short_paper(paper_spec).model_dump(exclude_none=True)
    data["trajectory"][1].update(radius=radius, duration=duration, turns=turns)
    data["trajectory"][1]["frame"]["position"][0] = x
    data["control"]["rate_hz"] = rate
    data["state_rate_hz"] = min(data["state_rate_hz"], rate)
    spec = MissionSpec.model_validate(data)
    started = time.monotonic()
    try:
        _, plan = plan_mission(spec)
    except MissionError:
        return
    assert math.isfinite(plan.duration) and plan.duration * rate <= 20_000_000
    assert time.monotonic() - started < 60, "planning must stay bounded"


@pytest.fixture(scope="module")
def paper_spec():
    from services.messages import load_mission
    from tests.support.paths import PAPER
    return load_mission(PAPER)
