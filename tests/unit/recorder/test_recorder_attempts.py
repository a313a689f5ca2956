"""A retried mission's recording (services.recorder.archive): the attempt that finished in the
mission's file, each earlier attempt closed and set apart, and each file's metadata saying which
attempt it holds."""

from __future__ import annotations

from services.messages import Keys, encode, mission_event
from services.recorder.archive import Archive
from services.recorder.reading import read_all, verify
from tests.support.missions import short_paper
from tests.support.viewer import mission_messages


class Clock:
    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def test_a_retried_mission_keeps_each_attempt_apart(tmp_path, paper_spec):
    spec = short_paper(paper_spec, rate_hz=200.0)
    flown = mission_messages(spec)
    by_topic = {}
    for topic, message in flown:
        by_topic.setdefault(topic, []).append(message)
    states = by_topic["state"]
    clock = Clock()
    archive = Archive(tmp_path, clock=clock)
    keys = Keys()

    def put(topic: str, message) -> None:
        assert archive.receive(keys.mission(spec.id, topic), encode(message)) == []

    def claimed_running(instance: str, attempt: int) -> None:
        for kind in ("claimed", "running"):
            put("events", mission_event(spec.id, kind, f"kinematics/{instance}", attempt=attempt,
                                        attempts=2))

    put("spec", by_topic["spec"][0])
    put("plan", by_topic["plan"][0])
    claimed_running("a", 1)
    for s in states[:40]:  # attempt 1 flies 40 states, then its instance dies
        put("state", s)
    claimed_running("b", 2)  # another instance flies it again from its start
    for s in states:
        put("state", s)
    put("summary", by_topic["summary"][0])
    put("events", mission_event(spec.id, "completed", "kinematics/b", attempt=2, attempts=2,
                                verdict="safe"))
    clock.now = 100.0
    archive.tick()
    assert spec.id not in archive.open

    [earlier] = sorted(tmp_path.glob(f"{spec.id}-*.attempt1.mcap"))
    [final] = [p for p in tmp_path.glob(f"{spec.id}-*.mcap") if ".attempt" not in p.name]
    assert earlier.with_suffix(".csv").is_file() and final.with_suffix(".csv").is_file()
    # Only the final file is announced as the mission's artifacts.
    assert [r.path for r in archive.take_closed()] == [final]

    first, first_info = read_all(earlier)
    assert first_info.footer and verify(earlier) == len(first)
    seqs = [m for m in first if m.topic == keys.mission(spec.id, "state")]
    assert len(seqs) == 40
    meta = first_info.meta("flyalong.result")
    assert meta["attempt"] == "1" and meta["superseded_by_attempt"] == "2"
    assert meta["status"] == "unfinished"

    last, info = read_all(final)
    assert info.footer and verify(final) == len(last)
    topics = [m.topic.rsplit("/", 1)[-1] for m in last if m.topic.startswith(keys.prefix)]
    assert topics[:2] == ["spec", "plan"]  # the attempt's file starts as the mission did
    got = [m.data for m in last if m.topic == keys.mission(spec.id, "state")]
    assert got == [encode(s) for s in states]  # every state of attempt 2, once, none of attempt 1
    meta = info.meta("flyalong.result")
    assert meta["attempt"] == "2" and meta["earlier_attempts"] == earlier.name
    assert meta["status"] == "completed" and meta["verdict"] == "safe"
    with open(final.with_suffix(".csv")) as f:
        assert sum(1 for _ in f) == len(states) + 1


def test_a_claim_of_the_same_attempt_changes_nothing(tmp_path, paper_spec):
    spec = short_paper(paper_spec, rate_hz=200.0)
    flown = mission_messages(spec)
    clock = Clock()
    archive = Archive(tmp_path, clock=clock)
    keys = Keys()
    for topic, message in flown:
        archive.receive(keys.mission(spec.id, topic), encode(message))
        if topic == "state":  # a second instance's claim of attempt 1, heard late
            archive.receive(keys.mission(spec.id, "events"),
                            encode(mission_event(spec.id, "claimed", "kinematics/x", attempt=1)))
    clock.now = 100.0
    archive.tick()
    assert not list(tmp_path.glob("*.attempt*"))
    assert len(list(tmp_path.glob("*.mcap"))) == 1
