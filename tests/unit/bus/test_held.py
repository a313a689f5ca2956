"""services.bus.share.Held: messages of a mission whose claim is settling, handed over once the
mission is this instance's, dropped if another's; `latest_only` keeps the last (a resend)."""

from __future__ import annotations

from services.bus.assign import Decision
from services.bus.share import Held


class Claims:
    """What Held asks of a Share: the decision for a mission, set by the test."""

    def __init__(self) -> None:
        self.decision: dict[str, Decision] = {}
        self.asked: list[str] = []

    def decide(self, mission_id: str) -> Decision:
        self.asked.append(mission_id)
        return self.decision.get(mission_id, Decision.WAIT)


def test_messages_wait_while_the_claim_settles_then_go_in_order():
    claims, got = Claims(), []
    held = Held(claims, got.append)  # type: ignore[arg-type]
    held.add("m", 1)
    held.add("m", 2)
    assert got == [] and held
    claims.decision["m"] = Decision.GO
    held.settle()
    assert got == [1, 2] and not held
    held.add("m", 3)  # decided: handed over at once
    assert got == [1, 2, 3]


def test_another_instances_mission_is_dropped():
    claims, got = Claims(), []
    held = Held(claims, got.append)  # type: ignore[arg-type]
    held.add("theirs", "spec")
    claims.decision["theirs"] = Decision.THEIRS
    held.settle()
    assert got == [] and not held


def test_latest_only_keeps_the_last_resend_and_asks_each_time():
    claims, got = Claims(), []
    held = Held(claims, got.append, latest_only=True)  # type: ignore[arg-type]
    for resend in ("spec-1", "spec-2", "spec-3"):
        held.add("m", resend)
    assert claims.asked == ["m", "m", "m"]  # every resend is decided on as it comes
    claims.decision["m"] = Decision.GO
    held.settle()
    assert got == ["spec-3"]
