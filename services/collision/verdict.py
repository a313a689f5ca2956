"""The mission's collision verdict from the per-state distances of every monitored pair.

Pure: fed (t, distances) state after state, it keeps the minimum over the mission and the
first time a pair came into contact (distance <= 0) and below the safety clearance.

A first time is not the time of the first state past the threshold: states come at the
mission's state rate (100 Hz by default), ten control steps apart. Between the last state
above the threshold and the first one at or below it, the distance of each pair that
crossed is interpolated linearly, and the earliest crossing gives the time and the pair.
Over one state interval the distance is smooth enough that this lands well within a control
step of the true crossing (tests/test_collision_missions.py checks it against the same
mission streamed at every control step).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from services.messages import CollisionSummary


@dataclass(frozen=True)
class Crossing:
    time: float  # interpolated time the pair's distance reached the level
    pair: int
    state_time: float  # of the first state at or past it


def first_crossing(level: float, t0: float | None, d0: np.ndarray | None, t1: float,
                   d1: np.ndarray, strict: bool) -> Crossing | None:
    """The earliest pair to get from above `level` at t0 to at/below it (`strict`: below) at
    t1, with its interpolated time; None if no pair is past the level at t1. With no previous
    state (t0 None) a pair past the level is past it from t1 on."""
    past = d1 < level if strict else d1 <= level
    if not past.any():
        return None
    idx = np.flatnonzero(past)
    if t0 is None or d0 is None:
        k = int(idx[np.argmin(d1[idx])])
        return Crossing(t1, k, t1)
    before = d0[idx]
    # A pair already past the level at t0 cannot be "first" here: the caller only asks while
    # no pair has crossed, so every before-value is above the level.
    frac = np.clip((before - level) / np.maximum(before - d1[idx], 1e-300), 0.0, 1.0)
    times = t0 + frac * (t1 - t0)
    j = int(np.argmin(times))
    return Crossing(float(times[j]), int(idx[j]), t1)


class VerdictTracker:
    def __init__(self, names: list[tuple[str, str]], safety_clearance: float) -> None:
        self.names = names
        self.margin = float(safety_clearance)
        self.states = 0
        self.min_distance = float("inf")
        self.min_time = 0.0
        self.min_pair = -1
        self.first_t: float | None = None
        self.contact: Crossing | None = None
        self.violation: Crossing | None = None
        self._prev: tuple[float, np.ndarray] | None = None

    def update(self, t: float, d: np.ndarray, nearest: int | None = None) -> tuple[bool, bool]:
        """Take one state's distances (`nearest`: the pair of the least, first of equals, when
        the caller has it already); (contact began now, margin first violated now)."""
        if self.first_t is None:
            self.first_t = t
        k = int(np.argmin(d)) if nearest is None else nearest
        m = float(d[k])
        if m < self.min_distance:
            self.min_distance, self.min_time, self.min_pair = m, t, k
        t0, d0 = self._prev if self._prev is not None else (None, None)
        new_contact = new_violation = False
        # The scalar tests first: most states cross nothing, and numpy calls cost µs each.
        if self.contact is None and m <= 0.0:
            self.contact = first_crossing(0.0, t0, d0, t, d, strict=False)
            new_contact = self.contact is not None
        if self.violation is None and m < self.margin:
            self.violation = first_crossing(self.margin, t0, d0, t, d, strict=True)
            new_violation = self.violation is not None
        self.states += 1
        self._prev = (t, d)
        return new_contact, new_violation

    def crossing_due(self, m: float) -> bool:
        """Whether the next update, with minimum distance m, will look for a first crossing
        (and read the previous state's distances of the pairs that crossed)."""
        return self._prev is not None and (
            (self.contact is None and m <= 0.0) or (self.violation is None and m < self.margin))

    def refine_previous(self, d: np.ndarray) -> None:
        """Replace the previous state's distances (a broad phase's bounds) by exact ones."""
        if self._prev is None:
            raise ValueError("refine_previous: no previous state")
        self._prev = (self._prev[0], d)

    def pair(self, k: int) -> tuple[str, str]:
        return self.names[k]

    def summary(self) -> CollisionSummary | None:
        """None before any state (nothing was checked)."""
        if self.states == 0:
            return None
        first = self.contact or self.violation
        verdict = "collision" if self.contact else "clearance-violated" if self.violation else "safe"
        return CollisionSummary(
            verdict=verdict, safety_clearance=self.margin, min_distance=self.min_distance,
            min_time=self.min_time, min_pair=self.names[self.min_pair],
            first_time=first.time if first else None,
            first_pair=self.names[first.pair] if first else None,
            pairs_checked=len(self.names), states_checked=self.states, checked_from=self.first_t,
        )
