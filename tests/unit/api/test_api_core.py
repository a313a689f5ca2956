"""The API's pure core: status from events, what a POST body becomes, SSE framing, cursors."""

from __future__ import annotations

import datetime as dt
import json
import time

import pytest
import yaml

from services.api import lifecycle, sse
from services.api.lifecycle import Progress, advance, reconcile
from services.api.store import BadCursor, decode_cursor, encode_cursor
from services.api.submission import (
    SubmissionError,
    check_robot,
    check_work,
    merge,
    read_body,
    resolve,
    work,
)
from services.messages import MissionEvent, MissionSpec, load_mission
from services.planner.limits import Limits
from tests.support.paths import PAPER


def ev(kind: str, service: str = "kinematics/a", **kw) -> MissionEvent:
    return MissionEvent(mission_id="m", kind=kind, service=service, wall_time=time.time(), **kw)


def paper_doc() -> dict:
    return yaml.safe_load(PAPER.read_text())


def presets(name: str) -> dict | None:
    return paper_doc() if name == "paper-circle" else None


# --- lifecycle --------------------------------------------------------------------------------


def test_status_moves_forward_only_and_the_first_outcome_stays():
    p = Progress("submitted")
    for kind in ("accepted", "running"):
        step = advance(p, ev(kind))
        assert step.changed
        p = step.progress
    assert p.status == "running" and p.holder == "kinematics/a"
    late = advance(p, ev("planned", "planner/b"))  # the planner's event overtaken by the kinematics'
    assert not late.changed and late.progress.status == "running"
    end = advance(p, ev("failed", reason="collision", sim_time=8.4, detail="touch"))
    assert end.ended and end.progress.status == "failed" and end.progress.reason == "collision"
    assert end.progress.sim_time == 8.4
    after = advance(end.progress, ev("completed"))
    assert not after.changed and after.progress.status == "failed"


def test_the_activity_is_the_latest_told_and_an_end_clears_it():
    p = advance(Progress("planned"), ev("queued", activity="waiting-for-checker")).progress
    assert (p.status, p.activity) == ("planned", "waiting-for-checker")  # queued ranks below planned
    p = advance(p, ev("running", activity="flying", sim_time=0.0)).progress
    assert (p.status, p.activity) == ("running", "flying")
    step = advance(p, ev("running", activity="waiting-for-check", sim_time=3.2, detail="behind"))
    assert not step.changed and step.progress.activity == "waiting-for-check"
    assert step.progress.sim_time == 3.2 and step.progress.detail == p.detail  # the status' own
    p = advance(step.progress, ev("warning", "recorder/r")).progress  # says no activity: kept
    assert p.activity == "waiting-for-check"
    end = advance(p, ev("completed", verdict="safe")).progress
    assert end.activity is None and end.status == "completed"


def test_running_marks_the_start():
    assert advance(Progress("planned"), ev("running")).started
    assert not advance(Progress("accepted"), ev("planned", "planner/x")).started


@pytest.mark.parametrize("status, holder, acknowledged, alive, action", [
    ("submitted", None, False, set(), "republish"),
    ("running", "kinematics/a", True, {"kinematics/a"}, "follow"),
    ("running", "kinematics/a", True, {"kinematics/b"}, "lost"),
    ("accepted", "planner/a", True, set(), "lost"),
    ("planned", "planner/a", True, set(), "follow"),  # it waits for a kinematics, not the planner
])
def test_reconcile_after_restart(status, holder, acknowledged, alive, action):
    assert reconcile(Progress(status, holder), acknowledged, alive) == action


def test_status_lists_are_consistent():
    assert set(lifecycle.WAITING) < set(lifecycle.ACTIVE)
    assert set(lifecycle.STATUSES) == set(lifecycle.ACTIVE) | set(lifecycle.TERMINAL)


# --- submissions ------------------------------------------------------------------------------


def test_the_recording_state_follows_the_recorders_words_and_nobody_else_s():
    state = lambda *events: lifecycle.recording_state(events)  # noqa: E731
    assert state() == lifecycle.RecordingState("pending")
    assert state(ev("claimed", "collision/c"), ev("warning", "api/x", reason="io")).state == "pending"
    claimed = ev("claimed", "recorder/a")
    assert state(claimed) == lifecycle.RecordingState("recording", "recorder/a")
    released = ev("released", "recorder/a", reason="io", detail="disk full: handed over after 9 messages")
    r = state(claimed, released)
    assert r.state == "handing-over" and r.recorder is None
    assert [(h.recorder, h.detail) for h in r.handovers] == [("recorder/a", released.detail)]
    # Taken over, then closed: recorded, by the one that took it, the handover kept.
    r = state(claimed, released, ev("claimed", "recorder/b"), ev("artifacts-ready", "recorder/b"))
    assert (r.state, r.recorder, len(r.handovers)) == ("recorded", "recorder/b", 1)
    # Nobody to take it: not recorded, with the recorder's reason; the mission's own outcome
    # (completed here) is no recorder's word and changes nothing.
    lost = ev("warning", "recorder/a", reason="io", detail="recorder: cannot write x: No space left")
    r = state(claimed, lost, ev("completed"))
    assert (r.state, r.reason) == ("not-recorded", lost.detail)
    # A recorder that came later and claimed the rest: recording again, from there.
    assert state(claimed, lost, ev("claimed", "recorder/c")).state == "recording"


def test_json_and_yaml_bodies_give_the_same_spec():
    doc = paper_doc()
    a = resolve(read_body(json.dumps(doc).encode(), "application/json"), presets)
    b = resolve(read_body(PAPER.read_bytes(), "application/yaml; charset=utf-8"), presets)
    assert a.spec == b.spec == load_mission(PAPER)
    assert a.request_hash == b.request_hash
    assert not a.generated_id


def test_a_spec_without_id_gets_one():
    doc = paper_doc()
    del doc["id"]
    sub = resolve(doc, presets)
    assert sub.generated_id and sub.spec.id.startswith("mission-")
    assert resolve(doc, presets).spec.id != sub.spec.id


def test_preset_with_overrides_merges_mappings_and_replaces_lists():
    sub = resolve({"preset": "paper-circle", "overrides": {"control": {"rate_hz": 500},
                                                           "initial": {"joints_deg": [0] * 6}}}, presets)
    assert sub.spec.id.startswith("paper-circle-") and sub.generated_id
    assert sub.spec.control.rate_hz == 500 and sub.spec.control.gain_position == 20.0
    assert sub.spec.initial.joints_deg == [0] * 6
    assert merge({"a": {"b": 1, "c": [1, 2]}}, {"a": {"c": [3]}}) == {"a": {"b": 1, "c": [3]}}
    named = resolve({"preset": "paper-circle", "overrides": {"id": "mine"}}, presets)
    assert named.spec.id == "mine" and not named.generated_id


def test_every_bad_field_is_named_as_the_cli_names_it():
    doc = paper_doc()
    doc["trajectory"][1]["radius"] = -1
    doc["state_rate_hz"] = 0
    with pytest.raises(SubmissionError) as err:
        resolve(doc, presets)
    fields = {e.field: e.message for e in err.value.errors}
    assert fields["trajectory[1].circle.radius"] == "Input should be greater than 0"
    assert "state_rate_hz" in fields
    assert "trajectory[1].circle.radius: Input should be greater than 0" in err.value.detail
    with pytest.raises(SubmissionError) as err:
        resolve({"preset": "paper-circle", "overrides": {"radius": 1}}, presets)
    assert err.value.errors[0].field == "overrides.radius"


@pytest.mark.parametrize("body, media, kind", [
    (b"{", "application/json", "malformed"),
    (b"a: [", "application/yaml", "malformed"),
    (b"\xff", "application/json", "malformed"),
    (b"id: x", "text/plain", "media-type"),
])
def test_unreadable_bodies(body, media, kind):
    with pytest.raises(SubmissionError) as err:
        read_body(body, media)
    assert err.value.kind == kind


@pytest.mark.parametrize("data", [None, [], "x", {"preset": 3}, {"preset": "nope"},
                                  {"preset": "paper-circle", "extra": 1},
                                  {"preset": "paper-circle", "overrides": []}])
def test_bad_submissions(data):
    with pytest.raises(SubmissionError):
        resolve(data, presets)


def test_work_is_bounded():
    spec = load_mission(PAPER)
    w = work(spec)
    assert w.duration == 85.0 and w.steps == 85_000 and w.states == 8_500
    check_work(spec, Limits(max_steps=85_000))
    with pytest.raises(SubmissionError) as err:
        check_work(spec, Limits(max_steps=84_999))
    assert err.value.kind == "too-large" and err.value.errors[0].field == "trajectory"
    assert "FLYALONG_MAX_STEPS" in err.value.detail
    with pytest.raises(SubmissionError) as err:
        check_work(spec, Limits(max_states=8_000))
    assert err.value.errors[0].field == "state_rate_hz"
    approach = MissionSpec.model_validate({**spec.model_dump(exclude_none=True),
                                           "trajectory": [{"type": "approach", "max_speed": 0.1},
                                                          *spec.model_dump()["trajectory"][1:]]})
    # The planner's own time at max_speed (1.875 · distance / max_speed) over the 5 m bound.
    assert work(approach).duration == pytest.approx(1.875 * 5.0 / 0.1 + 65.0)


# --- SSE and cursors --------------------------------------------------------------------------


def test_sse_frames():
    e = ev("running", sim_time=0.0)
    text = sse.event_frame(7, e).decode()
    assert text.startswith("id: 7\ndata: {") and text.endswith("}\n\n")
    assert MissionEvent.model_validate_json(text.split("data: ", 1)[1]) == e
    multi = sse.frame('{"a":\n1}', event="state").decode()
    assert multi == 'event: state\ndata: {"a":1}\n\n'
    assert sse.parse_last_event_id(None) is None and sse.parse_last_event_id(" 12 ") == 12
    for bad in ("x", "-1", "1.5"):
        with pytest.raises(ValueError):
            sse.parse_last_event_id(bad)


def test_cursor_round_trip_and_garbage():
    t = dt.datetime(2026, 1, 2, 3, 4, 5, 678901, tzinfo=dt.UTC)
    assert decode_cursor(encode_cursor(t, "abc")) == (t, "abc")
    for bad in ("", "x", "!!!", encode_cursor(t, "a")[:-3]):
        with pytest.raises(BadCursor):
            decode_cursor(bad)


# --- artifacts ------------------------------------------------------------------------------


def test_artifact_paths_never_leave_their_folder(tmp_path):
    from services.api.artifacts import ArtifactMissing, find_recording, inside

    root = tmp_path / "rec"
    root.mkdir()
    (tmp_path / "secret").write_text("x")
    (root / "link.mcap").symlink_to(tmp_path / "secret")
    for bad in (root / ".." / "secret", root / "link.mcap"):
        with pytest.raises(ArtifactMissing):
            inside(root, bad)
    assert inside(root, root / "a.mcap") == (root / "a.mcap").resolve()
    for name in ("m-20260101-120000.mcap", "m-20260101-130000.mcap", "m-20260101-130000-2.mcap",
                 "m-x-20260101-140000.mcap", "m-20260101-150000.csv", "m-junk.mcap"):
        (root / name).write_bytes(b"")
    assert find_recording(root, "m").name == "m-20260101-130000-2.mcap"
    assert find_recording(root, "m-x").name == "m-x-20260101-140000.mcap"
    assert find_recording(root, "n") is None and find_recording(tmp_path / "none", "m") is None


def test_the_segment_kinds_serve_the_stow_with_its_schema_and_hints():
    """GET /segment-kinds, which the dashboard builds a segment's form from (page-new.js):
    every kind, the stow among them, with its spec's schema, form hints and a new segment."""
    from services.api.routes_catalog import segment_kinds
    from services.messages.segments import KINDS

    kinds = {k.name: k for k in segment_kinds(ctx=None)}
    assert set(kinds) == set(KINDS) and "stow" in kinds
    stow = kinds["stow"]
    props = stow.spec_schema["properties"]
    assert stow.spec_schema["required"] == ["type", "duration"]
    assert props["profile"]["enum"] == ["quintic", "trapezoid"] and props["profile"]["default"] == "quintic"
    assert props["duration"]["exclusiveMinimum"] == 0
    assert stow.hints["duration"]["unit"] == "s" and "stowed pose" in stow.hints["duration"]["hint"]
    assert stow.new == {"type": "stow", "duration": 20, "profile": "quintic"}
    assert "SRDF" in stow.description



def test_a_stow_for_a_robot_without_a_stowed_state_is_refused_at_the_door(tmp_path):
    import re
    import shutil

    stow = load_mission(PAPER.with_name("paper-stow.yaml"))
    check_robot(stow)  # the chaser has one
    bare = tmp_path / "bare"
    shutil.copytree(PAPER.parents[1] / "chaser", bare)
    srdf = bare / "chaser.srdf"
    srdf.write_text(re.sub(r"<group_state.*?</group_state>", "", srdf.read_text(), flags=re.S))
    spec = stow.model_copy(update={"robot": str(bare / "chaser.urdf")})
    with pytest.raises(SubmissionError) as err:
        check_robot(spec)
    index = next(i for i, s in enumerate(stow.trajectory) if s.type == "stow")
    assert err.value.kind == "validation" and err.value.errors[0].field == f"trajectory[{index}]"
    assert "has no SRDF group_state 'stowed'" in err.value.errors[0].message
    check_robot(stow.model_copy(update={"robot": "hubble"}))  # left to the planner, which names it
    check_robot(load_mission(PAPER))  # no stow: the robot is not even loaded


@pytest.mark.parametrize("change, field, words", [
    ({"robot": "chaser"}, "trajectory[3]", "'slew' needs reaction wheels, and robot 'chaser'"),
    ({"robot": "chaser", "attitude": (1, "hold")}, "trajectory[1].attitude",
     "'hold' needs reaction wheels"),
    ({"swap": True}, "trajectory[2]", "a restabilize ends the mission"),
])
def test_attitude_control_the_robot_cannot_give_is_refused_at_the_door(change, field, words):
    spec = load_mission(PAPER.with_name("paper-four-phases.yaml"))
    check_robot(spec)  # chaser-wheels has wheels and a stowed state; the restabilize is last
    data = spec.model_dump(exclude_none=True)
    if "robot" in change:
        data["robot"] = change["robot"]
    if "attitude" in change:
        i, mode = change["attitude"]
        data["trajectory"][i]["attitude"] = mode
    if change.get("swap"):
        data["trajectory"][2], data["trajectory"][3] = data["trajectory"][3], data["trajectory"][2]
    with pytest.raises(SubmissionError) as err:
        check_robot(MissionSpec.model_validate(data))
    assert err.value.kind == "validation" and err.value.errors[0].field == field
    assert words in err.value.errors[0].message
