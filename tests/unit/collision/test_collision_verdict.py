"""The verdict rules on made-up distance streams: safe / clearance-violated / collision, the
first time by interpolation between states, the earliest pair (not the deepest), the minimum."""

from __future__ import annotations

import numpy as np
import pytest

from services.collision import VerdictTracker, first_crossing

NAMES = [("link2", "carrier/bus"), ("end_detector", "target/bus"), ("link2", "link4")]


def feed(tracker: VerdictTracker, times, rows) -> None:
    for t, d in zip(times, rows, strict=True):
        tracker.update(t, np.array(d, float))


def test_nothing_checked_is_no_verdict():
    assert VerdictTracker(NAMES, 0.05).summary() is None


def test_far_from_everything_is_safe_with_its_minimum():
    tr = VerdictTracker(NAMES, 0.05)
    feed(tr, [0.0, 0.01, 0.02], [[0.3, 0.2, 0.5], [0.3, 0.07, 0.5], [0.3, 0.09, 0.5]])
    s = tr.summary()
    assert s.verdict == "safe" and s.first_time is None and s.first_pair is None
    assert (s.min_distance, s.min_time, s.min_pair) == (0.07, 0.01, ("end_detector", "target/bus"))
    assert (s.states_checked, s.pairs_checked, s.safety_clearance) == (3, 3, 0.05)


def test_exactly_at_the_margin_is_not_below_it():
    tr = VerdictTracker(NAMES, 0.05)
    feed(tr, [0.0, 0.01], [[0.3, 0.05, 0.5], [0.3, 0.05, 0.5]])
    assert tr.summary().verdict == "safe"


def test_below_the_margin_is_violated_with_the_interpolated_time():
    tr = VerdictTracker(NAMES, 0.05)
    # end_detector/target falls linearly 0.08 -> 0.02 between t = 1.00 and 1.01 s: it passes
    # 0.05 half-way, at 1.005 s.
    feed(tr, [0.99, 1.0, 1.01, 1.02], [[0.3, 0.09, 0.5], [0.3, 0.08, 0.5], [0.3, 0.02, 0.5],
                                       [0.3, 0.06, 0.5]])
    s = tr.summary()
    assert s.verdict == "clearance-violated" and s.first_pair == ("end_detector", "target/bus")
    assert s.first_time == pytest.approx(1.005, abs=1e-12)
    assert s.min_distance == 0.02 and s.min_time == 1.01


def test_contact_wins_over_the_margin_and_gives_its_own_first_time():
    tr = VerdictTracker(NAMES, 0.05)
    feed(tr, [0.0, 0.1, 0.2], [[0.2, 0.04, 0.5], [0.1, 0.04, 0.5], [-0.1, 0.04, 0.5]])
    s = tr.summary()
    assert s.verdict == "collision" and s.first_pair == ("link2", "carrier/bus")
    assert s.first_time == pytest.approx(0.15)  # 0.1 -> -0.1 crosses 0 half-way
    assert tr.violation is not None and tr.violation.time == 0.0  # below the margin from the start


def test_touching_is_contact():
    tr = VerdictTracker(NAMES, 0.05)
    feed(tr, [0.0, 0.1], [[0.02, 0.3, 0.5], [0.0, 0.3, 0.5]])
    assert tr.summary().verdict == "collision" and tr.summary().first_time == pytest.approx(0.1)


def test_first_pair_is_the_earliest_crossing_not_the_deepest():
    """Two pairs cross 0 between the same two states: the one that crossed earlier in the
    interval is the first contact even though the other is deeper at the second state. Swap
    the two and the answer swaps."""
    tr = VerdictTracker(NAMES, 0.0)
    # pair 0: 0.01 -> -0.02 crosses at 1/3 of the interval; pair 2: 0.09 -> -0.09 at 1/2.
    feed(tr, [0.0, 1.0], [[0.01, 0.5, 0.09], [-0.02, 0.5, -0.09]])
    assert tr.summary().first_pair == ("link2", "carrier/bus")
    assert tr.summary().first_time == pytest.approx(1 / 3)
    assert tr.summary().min_pair == ("link2", "link4")  # the deepest is the minimum, not the first
    tr = VerdictTracker(NAMES, 0.0)
    feed(tr, [0.0, 1.0], [[0.09, 0.5, 0.01], [-0.09, 0.5, -0.02]])
    assert tr.summary().first_pair == ("link2", "link4") and tr.summary().first_time == pytest.approx(1 / 3)


def test_in_contact_at_the_first_state_is_contact_from_then():
    tr = VerdictTracker(NAMES, 0.05)
    feed(tr, [2.5, 2.6], [[0.3, 0.2, -0.01], [0.3, 0.2, 0.02]])
    s = tr.summary()
    assert s.verdict == "collision" and s.first_time == 2.5 and s.first_pair == ("link2", "link4")


def test_update_says_when_contact_begins_once():
    tr = VerdictTracker(NAMES, 0.05)
    flags = [tr.update(t, np.array(d)) for t, d in
             [(0.0, [0.3, 0.2, 0.5]), (0.1, [0.03, 0.2, 0.5]), (0.2, [-0.01, 0.2, 0.5]),
              (0.3, [-0.02, 0.2, 0.5])]]
    assert flags == [(False, False), (False, True), (True, False), (False, False)]


def test_first_crossing_is_linear_interpolation():
    c = first_crossing(0.05, 1.0, np.array([0.25]), 2.0, np.array([0.0]), strict=True)
    assert c is not None and c.time == pytest.approx(1.8) and c.state_time == 2.0
    assert first_crossing(0.0, 1.0, np.array([0.2]), 2.0, np.array([0.1]), strict=False) is None
