"""The text log a recording writes beside it (the CSV): a row per state, the same whether the
state's line is read once or parsed, a deleted file recreated with its header, and its flushes
on the recording's clock."""

from __future__ import annotations

import csv

import pydantic_core

from services import native
from services.messages import (
    RobotState,
)
from services.recorder import (
    Recording,
    TextLog,
    csv_header,
    csv_row,
    textlog,
)
from services.recorder.reading import read_all
from tests.support.recorder import (
    Clock,
    state_json,
    write_states,
)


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
