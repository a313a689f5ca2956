"""The one decision of a mission's outcome (services.kinematics.outcome) and its exit codes."""

from __future__ import annotations

import pytest

from services.kinematics import decide, exit_code, unchecked
from services.messages import Clearance, CollisionSummary, Failure, PairDistance


def verdict(kind: str, states: int = 100, first: float | None = None) -> CollisionSummary:
    return CollisionSummary(verdict=kind, safety_clearance=0.05, min_distance=0.01, min_time=1.0,
                            min_pair=("a", "b"), first_time=first,
                            first_pair=("a", "b") if first is not None else None,
                            pairs_checked=3, states_checked=states)


def contact(t: float) -> Clearance:
    pair = PairDistance(a="probe", b="bus", distance=-0.001, point_a=[0, 0, 0], point_b=[0, 0, 0])
    return Clearance(mission_id="m", seq=1, t=t, min_distance=-0.001, closest=pair,
                     in_collision=True, below_margin=True, closest_pairs=[pair])


def test_a_clean_mission_completes_with_the_checks_verdict():
    for kind in ("safe", "clearance-violated"):
        status, v, failure, _ = decide(None, verdict(kind), states=100)
        assert (status, v, failure) == ("completed", kind, None)


def test_a_contact_fails_the_mission_at_the_first_contact_time():
    status, v, failure, _ = decide(None, verdict("collision", first=8.401), 100, contact(8.41))
    assert (status, v) == ("failed", "collision")
    assert failure == Failure(reason="collision", time=8.401, detail="a touches b at t=8.401 s")


def test_the_earlier_failure_wins():
    tracking = Failure(reason="tracking", time=5.0, detail="over the bound")
    assert decide(tracking, verdict("collision", first=8.0), 100)[2] == tracking
    assert decide(tracking, verdict("collision", first=4.0), 100)[2].reason == "collision"


def test_a_cancel_is_cancelled_unless_a_contact_came_first():
    cancel = Failure(reason="cancelled", time=3.0, detail="cancelled by me")
    status, v, failure, c = decide(cancel, verdict("safe"), 100)
    assert (status, v, failure) == ("cancelled", "unchecked", cancel)
    assert decide(cancel, verdict("collision", first=2.0), 100)[0] == "failed"


def test_a_mission_that_ended_before_its_plan_is_never_safe():
    """Clear over what was flown, but the trajectory asked for was not all flown."""
    for reason in ("cancelled", "torque-limit", "tracking"):
        end = Failure(reason=reason, time=3.0, detail="")
        status, v, _, c = decide(end, verdict("safe"), 100)
        assert v == "unchecked" and "the rest of its plan was never flown" in c.detail
        assert f"ended {status} at t=3.00 s" in c.detail and c.states_checked == 100
    # what was seen stays seen
    late = Failure(reason="tracking", time=9.0, detail="")
    assert decide(late, verdict("clearance-violated"), 100)[1] == "clearance-violated"


def test_a_safe_verdict_over_fewer_states_than_flown_is_unchecked():
    status, v, _, c = decide(None, verdict("safe", states=60), states=100)
    assert (status, v) == ("completed", "unchecked") and c.detail == "60 of 100 states checked"
    # A violation seen is a violation, however much was seen.
    assert decide(None, verdict("clearance-violated", states=60), 100)[1] == "clearance-violated"


def test_a_contact_without_a_verdict_still_fails_as_a_collision():
    status, v, failure, _ = decide(None, unchecked(0.05, "no answer"), 10, contact(2.5))
    assert (status, v, failure.reason, failure.time) == ("failed", "collision", "collision", 2.5)
    assert "probe touches bus" in failure.detail


@pytest.mark.parametrize("status, v, code", [
    ("completed", "safe", 0), ("completed", "clearance-violated", 4), ("completed", "unchecked", 4),
    ("failed", "collision", 1), ("failed", "unchecked", 1), ("cancelled", "safe", 5),
])
def test_exit_codes(status, v, code):
    assert exit_code(status, v) == code
