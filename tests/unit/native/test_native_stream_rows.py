"""native/stream_rows.cpp (services.native.state_numbers, clearance_numbers) and the viewer's
rows made of them (services.viewer.rows): a block the compiled reader takes is what pydantic
reads, value for value and bit for bit; whatever it declines goes line by line through the
pydantic path (the oracle), which says what is wrong. Checked on a real mission's blocks, on
lines changed at random, and through the whole ViewerModel."""

from __future__ import annotations

import pydantic_core
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from services import native
from services.messages import Clearance, DecodeError, RobotState, decode, encode
from services.viewer import mission as ms
from services.viewer import model as vm
from services.viewer import rows
from tests.support.lines import EDITS, ID, edited
from tests.support.missions import short_paper
from tests.support.viewer import mission_messages

CHASER = ms.RobotInfo("chaser", 6, (0.0123, -0.0045, 0.0317))  # a lever with every component


@pytest.fixture(scope="module")
def messages(paper_spec):
    return mission_messages(short_paper(paper_spec))


@pytest.fixture(scope="module")
def state_lines(messages) -> list[bytes]:
    return [encode(m) for t, m in messages if t == "state"]


@pytest.fixture(scope="module")
def clearance_lines(messages) -> list[bytes]:
    return [encode(m) for t, m in messages if t == "clearance"]


def blocks(lines: list[bytes], size: int) -> list[bytes]:
    return [b"\n".join(lines[i:i + size]) for i in range(0, len(lines), size)]


def fresh_view(capacity: int = 8192) -> ms.MissionView:
    v = ms.MissionView(ID, ID, "live", capacity)
    v.robot = CHASER
    return v


def history(h) -> tuple:
    return (h.count, h.stride, h.offered, h.view().tobytes(),
            None if h.last is None else h.last.tobytes())


def oracle_states(lines: list[bytes], capacity: int = 8192) -> ms.MissionView:
    v = fresh_view(capacity)
    for line in lines:
        v.on_state(decode(RobotState, line), lambda *_: CHASER)
    return v


def oracle_clearances(lines: list[bytes], capacity: int = 8192) -> ms.MissionView:
    v = fresh_view(capacity)
    for line in lines:
        v.on_clearance(decode(Clearance, line))
    return v


# ---- a real mission


def test_a_missions_state_blocks_are_read_as_pydantic_reads_them(state_lines):
    assert native.available(), native.missing()  # built by `make install`
    assert len(state_lines) > 1000
    for capacity in (8192, 64):  # and thinned: History.extend against append
        oracle = oracle_states(state_lines, capacity)
        fast = fresh_view(capacity)
        for block in blocks(state_lines, 64):
            got = rows.state_rows(block, ID, CHASER.base_lever)
            assert got is not None
            assert fast.on_state_rows(got)
        assert history(fast.states) == history(oracle.states)
        assert fast.states_received == oracle.states_received == len(state_lines)
        assert fast.status == oracle.status == "running"


def test_a_missions_clearance_blocks_are_read_as_pydantic_reads_them(clearance_lines):
    assert len(clearance_lines) > 1000
    oracle = oracle_clearances(clearance_lines, 64)
    fast = fresh_view(64)
    for block in blocks(clearance_lines, 50):
        got = rows.clearance_rows(block, ID)
        assert got is not None
        assert fast.on_clearance_rows(*got)
    assert history(fast.clearances) == history(oracle.clearances)
    assert fast.pairs == oracle.pairs and len(fast.pairs) > 1


def test_blocks_of_another_mission_or_an_impossible_id_are_declined(state_lines, clearance_lines):
    assert rows.state_rows(state_lines[0], "other", CHASER.base_lever) is None
    assert rows.clearance_rows(clearance_lines[0], "other") is None
    long_id = "a" * 64  # a key may name it, no message may carry it
    line = state_lines[0].replace(f'"{ID}"'.encode(), f'"{long_id}"'.encode())
    assert rows.state_rows(line, long_id, CHASER.base_lever) is None
    with pytest.raises(DecodeError):
        decode(RobotState, line)
    # One bad line declines its whole block (the Python path then reads each line).
    block = b"\n".join([state_lines[0], b"{}", state_lines[1]])
    assert rows.state_rows(block, ID, CHASER.base_lever) is None


@settings(max_examples=300, deadline=None)
@given(st.one_of(st.from_regex(r"[a-z0-9-]{0,70}", fullmatch=True), st.text(max_size=70)))
def test_a_mission_id_is_read_exactly_where_a_message_may_carry_it(state_lines, mission_id):
    line = state_lines[0].replace(f'"{ID}"'.encode(), pydantic_core.to_json(mission_id))
    got = native.state_numbers(line, mission_id)
    try:
        valid = decode(RobotState, line).mission_id == mission_id
    except DecodeError:
        valid = False
    if mission_id.isascii() and "\\" not in mission_id and '"' not in mission_id \
            and mission_id.isprintable():
        assert (got is not None) == valid, mission_id
    else:
        assert got is None or valid


# ---- lines changed at random


def taken_by_pydantic(model, line: bytes) -> bool:
    try:
        return decode(model, line).mission_id == ID
    except DecodeError:
        return False


@settings(max_examples=400, deadline=None)
@given(st.integers(0, 10**6), st.lists(EDITS, min_size=1, max_size=3))
def test_changed_state_lines_are_read_as_pydantic_reads_them_or_declined(state_lines, which, edits):
    line = state_lines[which % len(state_lines)]
    plain_number = True
    for edit in edits:
        line, number = edited(line, edit)
        plain_number = plain_number and number
    got = rows.state_rows(line, ID, CHASER.base_lever)
    valid = taken_by_pydantic(RobotState, line)
    if plain_number and valid:
        assert got is not None  # a number changed for another is still read here
    if got is None:
        return
    assert valid  # never a line pydantic would not take
    oracle, fast = oracle_states([line]), fresh_view()
    taken = fast.on_state_rows(got)
    assert taken == (oracle.states is not None)
    if taken:
        assert history(fast.states) == history(oracle.states)


@settings(max_examples=400, deadline=None)
@given(st.integers(0, 10**6), st.lists(EDITS, min_size=1, max_size=3))
def test_changed_clearance_lines_are_read_as_pydantic_reads_them_or_declined(clearance_lines, which,
                                                                            edits):
    line = clearance_lines[which % len(clearance_lines)]
    plain_number = True
    for edit in edits:
        line, number = edited(line, edit)
        plain_number = plain_number and number
    got = rows.clearance_rows(line, ID)
    valid = taken_by_pydantic(Clearance, line)
    if plain_number and valid:
        assert got is not None
    if got is None:
        return
    assert valid
    oracle, fast = oracle_clearances([line]), fresh_view()
    assert fast.on_clearance_rows(*got)
    assert history(fast.clearances) == history(oracle.clearances)
    assert fast.pairs == oracle.pairs


# ---- the whole model, either way


def feed_blocks(model: vm.ViewerModel, messages, bad: bool) -> None:
    states = [encode(m) for t, m in messages if t == "state"]
    clearances = [encode(m) for t, m in messages if t == "clearance"]
    for topic, message in messages:
        if topic not in ("state", "clearance"):
            model.ingest(ID, topic, encode(message))
        if topic == "plan":  # the stream in blocks, as the gate publishes it
            for i, block in enumerate(blocks(states, 40)):
                if bad and i == 3:  # a line that does not fit the robot, one going back in time
                    wrong = decode(RobotState, states[0]).model_copy(update={"q": [0.0] * 4})
                    block = block + b"\n" + encode(wrong)
                if bad and i == 5:
                    block = block + b"\n" + states[0]
                model.ingest(ID, "state", block)
            for block in blocks(clearances, 40):
                model.ingest(ID, "clearance", block)


def snapshot(model: vm.ViewerModel) -> tuple:
    v = model.missions[ID]
    plots = model.plots()
    assert plots is not None
    return (history(v.states), history(v.clearances), v.pairs, v.states_received, v.states_rejected,
            v.status, v.verdict_text, {k: (p.count, p.text) for k, p in v.problems.items()},
            model.selected, plots.t.tobytes(), plots.joints_deg.tobytes(), plots.drift_deg.tobytes(),
            plots.clearance_mm.tobytes())


@pytest.mark.parametrize("bad", [False, True])
def test_the_viewer_takes_a_mission_the_same_with_or_without_the_reader(messages, monkeypatch, bad):
    taken: list[bool] = []
    fast_model = vm.ViewerModel(capacity=256)
    block_of = fast_model._ingest_block

    def counted(*args, **kwargs) -> bool:
        taken.append(block_of(*args, **kwargs))
        return taken[-1]

    monkeypatch.setattr(fast_model, "_ingest_block", counted)
    feed_blocks(fast_model, messages, bad)
    monkeypatch.setenv("FLYALONG_CORE", "python")
    oracle_model = vm.ViewerModel(capacity=256)
    feed_blocks(oracle_model, messages, bad)
    assert snapshot(fast_model) == snapshot(oracle_model)
    # The reader took the blocks, but for the two bad ones (then pydantic, which said why).
    assert taken.count(False) == (2 if bad else 0) and len(taken) > 40
    if bad:
        problems = fast_model.missions[ID].problems["state"].text
        assert "goes back" in problems or "q has 4 values" in problems
