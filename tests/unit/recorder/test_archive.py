"""The archive's lifecycle (services.recorder.archive): one recording per mission, finished after
its end, its collision verdict, idleness or the close, and its I/O failures reported once per
mission (a disk filled in the middle of one included) while the others go on."""

from __future__ import annotations

from pathlib import Path

import pytest

from services.messages import (
    Keys,
    MissionEvent,
    encode,
    mission_event,
)
from services.recorder.archive import Archive
from services.recorder.reading import read_all, verify
from services.recorder.recover import recover
from tests.support.missions import short_paper
from tests.support.recorder import (
    Clock,
    bus_messages,
    state_json,
    summary,
)
from tests.support.system import small_disk_at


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


def test_what_comes_after_a_finished_end_opens_no_second_file(tmp_path, paper_spec):
    """A kinematics cut off from the bus says its end seconds after the monitor's (it never
    heard it): the mission's recording is the one it has, the late outcome is not another."""
    clock = Clock()
    a = Archive(tmp_path, clock=clock)
    spec = short_paper(paper_spec)
    feed(a, spec.id, "spec", spec)
    feed(a, spec.id, "state", state_json(spec.id, 0, 0.0))
    feed(a, spec.id, "events", mission_event(spec.id, "failed", "monitor/1", reason="service-lost",
                                             verdict="unchecked"))
    clock.now = 20.0
    a.tick()
    [done] = a.finished
    late = summary(spec.id).model_copy(update={"status": "failed"})
    feed(a, spec.id, "summary", late)
    feed(a, spec.id, "events", event(spec.id, "failed", reason="service-lost"))
    assert spec.id not in a.open and a.ended[spec.id] == 2
    assert sorted(tmp_path.glob("*.mcap")) == [done.path]
    feed(a, spec.id, "spec", spec)  # the same id submitted again: a new run, a new file
    assert a.open[spec.id].recording.path != done.path and spec.id not in a.ended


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


def test_a_recording_that_takes_a_mission_over_says_from_whom_and_asks_for_its_start(tmp_path):
    """Another recorder released the mission (it could not write): the recording that begins
    with its `released` event holds the handover in its metadata, and the mission's start (the
    spec and plan the planner keeps) is asked for; what it misses is said (`gap`)."""
    a = Archive(tmp_path, recorder="recorder/me")
    release = mission_event("m", "released", "recorder/other", reason="io", wall_time=1234.5,
                            detail="recorder/other: cannot write x: No space left on device: "
                                   "handed over after 40 messages, states to t=0.600 s")
    assert feed(a, "m", "events", release) == []
    assert a.missed_start("m")
    for i in range(31, 40):
        feed(a, "m", "state", state_json("m", i, i / 50))
    assert a.missed_start("m")
    feed(a, "m", "spec", b'{"id": "m"}')  # the planner's answer (any payload is recorded)
    assert not a.missed_start("m")
    a.close_all()
    [r] = a.finished
    _, info = read_all(r.path)
    result = info.meta("flyalong.result")
    assert result["handed_over_from"] == "recorder/other"
    assert result["handed_over_at"] == "1234.5"
    assert "after 40 messages, states to t=0.600 s" in result["handed_over_detail"]
    assert result["gap"] == "no states before t=0.620 s"


def test_its_own_release_and_a_claim_are_no_handover(tmp_path):
    a = Archive(tmp_path, recorder="recorder/me")
    feed(a, "m", "events", mission_event("m", "released", "recorder/me", reason="io"))
    feed(a, "n", "events", mission_event("n", "released", "kinematics/k", reason="io"))
    feed(a, "o", "events", mission_event("o", "claimed", "recorder/other"))
    assert not any(a.missed_start(m) for m in ("m", "n", "o"))
    a.close_all()
    for r in a.finished:
        assert "handed_over_from" not in read_all(r.path)[1].meta("flyalong.result")


def test_a_problem_says_how_far_it_got_and_whether_the_mission_had_ended(tmp_path):
    clock = Clock()
    a = Archive(tmp_path, clock=clock)
    for i in range(5):
        feed(a, "m", "state", state_json("m", i, i / 50))
    a.open["m"].recording.path.unlink()  # cleaned out under it: its writes go nowhere now
    assert feed(a, "m", "state", state_json("m", 5, 0.1)) == []  # write() itself succeeds
    clock.now = 1.0  # its flush is due, and finds the file gone
    [p] = a.tick()
    assert p.mission_id == "m" and "deleted while it was being written" in p.error
    assert p.messages == 6 and p.last_t == 0.1 and not p.ended
    assert p.where == "after 6 messages, states to t=0.100 s"
    assert "m" in a.lost and "m" not in a.open
    # The end came before the file was lost (its close failed): nothing left to hand over.
    feed(a, "n", "state", state_json("n", 0, 0.0))
    feed(a, "n", "events", event("n", "completed"))
    a.open["n"].recording.path.unlink()
    [q] = a.close_all()
    assert q.mission_id == "n" and q.ended
