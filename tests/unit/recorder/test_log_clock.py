"""The recorder's clock (services.recorder.clock): each message's log time, and the mission's
outcome, decided once by its first terminal event."""

from __future__ import annotations

from services.recorder.clock import LogClock, Outcome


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
