"""The mission book: a dead holder ends its missions, nobody else's."""

from __future__ import annotations

from services.messages import MissionEvent
from services.monitor.book import MissionBook


def ev(mid: str, kind: str, service: str) -> MissionEvent:
    return MissionEvent(mission_id=mid, kind=kind, service=service, wall_time=0.0)  # type: ignore[arg-type]


def test_dead_kinematics_fails_the_missions_it_runs():
    b = MissionBook()
    b.on_liveliness("kinematics", "h-1", True)
    b.on_event(ev("a", "running", "kinematics/h-1"), 0.0)
    b.on_event(ev("b", "running", "kinematics/h-2"), 0.0)
    b.on_event(ev("c", "completed", "kinematics/h-1"), 0.0)
    out = b.on_liveliness("kinematics", "h-1", False)
    assert [(v.mission_id, v.reason, v.detail) for v in out] == [
        ("a", "service-lost", "kinematics service lost (h-1)")]
    assert b.on_liveliness("kinematics", "h-1", False) == []  # only once
    assert "b" in b.missions


def test_planned_mission_waits_for_a_kinematics_then_fails():
    b = MissionBook(unclaimed_timeout=5.0)
    b.on_event(ev("a", "planned", "planner/p"), 10.0)
    assert b.on_liveliness("planner", "p", False) == []  # the planner's part is done
    assert b.on_tick(14.0) == []
    (v,) = b.on_tick(15.5)
    assert v.mission_id == "a" and "no kinematics service took" in v.detail
    b.on_event(ev("a", "running", "kinematics/k"), 16.0)  # too late: it stays ended
    assert "a" not in b.missions


def test_resubmitted_id_is_followed_again():
    b = MissionBook()
    b.on_event(ev("a", "failed", "planner/p"), 0.0)
    b.on_event(ev("a", "accepted", "planner/p"), 1.0)
    assert "a" in b.missions


def test_a_late_planned_event_does_not_step_a_running_mission_back():
    b = MissionBook(unclaimed_timeout=5.0)
    b.on_event(ev("a", "accepted", "planner/p"), 0.0)
    b.on_event(ev("a", "running", "kinematics/k"), 0.1)
    b.on_event(ev("a", "planned", "planner/p"), 0.2)  # overtaken on the way
    assert b.on_tick(100.0) == []
    assert b.missions["a"].holder == "kinematics/k"
    (v,) = b.on_liveliness("kinematics", "k", False)
    assert v.mission_id == "a"


def claim(mid: str, service: str, attempt: int, attempts: int) -> MissionEvent:
    return MissionEvent(mission_id=mid, kind="claimed", service=service, wall_time=0.0,
                        attempt=attempt, attempts=attempts)


def test_a_mission_with_a_retry_left_waits_for_the_next_attempt():
    b = MissionBook()
    b.on_event(claim("a", "kinematics/k-1", 1, 2), 0.0)
    b.on_event(ev("a", "running", "kinematics/k-1"), 0.1)
    b.on_event(claim("b", "kinematics/k-1", 1, 2), 0.0)
    assert b.on_liveliness("kinematics", "k-1", False, now=1.0) == []
    # "a" is claimed again (attempt 2) in time; "b" is not.
    b.on_event(claim("a", "kinematics/k-2", 2, 2), 1.5)
    b.on_event(ev("b", "queued", "kinematics/k-1"), 1.6)  # late, from the dead one: nothing
    out = b.on_tick(3.5)
    assert [(v.mission_id, v.reason) for v in out] == [("b", "service-lost")]
    assert "attempt 1 of 2" in out[0].detail
    assert b.missions["a"].holder == "kinematics/k-2"
    # The second attempt's holder dies too: no attempt is left.
    out = b.on_liveliness("kinematics", "k-2", False, now=4.0)
    assert [(v.mission_id, v.reason) for v in out] == [("a", "service-lost")]


def test_claims_of_collision_and_recorder_hold_nothing():
    b = MissionBook()
    b.on_event(ev("a", "planned", "planner/p"), 0.0)
    b.on_event(claim("a", "collision/c-1", 1, 1), 0.0)
    b.on_event(claim("a", "recorder/r-1", 1, 1), 0.0)
    assert b.on_liveliness("collision", "c-1", False, now=1.0) == []
    assert b.missions["a"].holder == "planner/p"
