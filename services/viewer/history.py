"""A bounded, evenly thinned record of a stream: what the viewer keeps of a mission.

An hour at 1 kHz is 3.6 million states; the viewer needs a few thousand to draw a trace, a
plot or a scrub position. `History` keeps at most `capacity` rows in one preallocated array:
it stores every `stride`-th sample and, when full, drops every other row and doubles the
stride. Memory is fixed from the first row on, the whole mission stays covered evenly, and
the resolution only coarsens (by halves) as the mission grows.
"""

from __future__ import annotations

import numpy as np


class History:
    def __init__(self, columns: int, capacity: int = 8192) -> None:
        if capacity < 4 or capacity % 2:
            raise ValueError("capacity must be an even number >= 4")
        self.capacity = capacity
        self.rows = np.empty((capacity, columns))
        self.count = 0  # rows held
        self.stride = 1  # one row kept per `stride` samples offered
        self.offered = 0  # samples offered so far
        self.last: np.ndarray | None = None  # the newest sample, kept or not

    @property
    def columns(self) -> int:
        return self.rows.shape[1]

    def append(self, row: np.ndarray) -> None:
        """Offer one sample (column 0 is its time, non-decreasing)."""
        self.last = np.array(row, dtype=float)  # a copy: the caller may reuse its buffer
        if self.offered % self.stride == 0:
            if self.count == self.capacity:
                self.rows[: self.capacity // 2] = self.rows[0 : self.capacity : 2]
                self.count = self.capacity // 2
                self.stride *= 2
            if self.offered % self.stride == 0:
                self.rows[self.count] = self.last
                self.count += 1
        self.offered += 1

    def extend(self, rows: np.ndarray) -> None:
        """Offer each of `rows` in turn (what `append` of each does), a block at once: the kept
        ones are every `stride`-th, copied in one slice between two halvings."""
        k = len(rows)
        if k == 0:
            return
        self.last = np.array(rows[-1], dtype=float)
        i = 0  # rows[i] is the next one offered
        while i < k:
            skip = -self.offered % self.stride  # to the next offered index the stride keeps
            if i + skip >= k:
                self.offered += k - i
                return
            i += skip
            self.offered += skip
            if self.count == self.capacity:
                self.rows[: self.capacity // 2] = self.rows[0 : self.capacity : 2]
                self.count = self.capacity // 2
                self.stride *= 2
                if self.offered % self.stride:
                    i += 1
                    self.offered += 1
                    continue
            kept = rows[i:k:self.stride][: self.capacity - self.count]
            self.rows[self.count : self.count + len(kept)] = kept
            self.count += len(kept)
            step = (len(kept) - 1) * self.stride + 1
            i += step
            self.offered += step

    def view(self) -> np.ndarray:
        """The rows held (a view: copy it to keep it past the next append)."""
        return self.rows[: self.count]

    def until(self, t: float) -> np.ndarray:
        """The rows with time <= t."""
        held = self.view()
        return held[: int(np.searchsorted(held[:, 0], t, side="right"))]

    def at(self, t: float) -> np.ndarray | None:
        """The sample to show at time t: the newest one at or before t (the very newest
        sample when t is at or past it)."""
        if self.last is None:
            return None
        if t >= self.last[0]:
            return self.last
        held = self.view()
        i = int(np.searchsorted(held[:, 0], t, side="right")) - 1
        return held[max(i, 0)]

    @property
    def t_first(self) -> float | None:
        return float(self.rows[0, 0]) if self.count else None

    @property
    def t_last(self) -> float | None:
        return float(self.last[0]) if self.last is not None else None

    @property
    def nbytes(self) -> int:
        return self.rows.nbytes


def thin(rows: np.ndarray, limit: int) -> np.ndarray:
    """At most `limit` rows, evenly spaced, always with the last one (what a line or a plot
    sends to the browser)."""
    if len(rows) <= limit:
        return rows
    idx = np.linspace(0, len(rows) - 1, limit).round().astype(int)
    return rows[idx]
