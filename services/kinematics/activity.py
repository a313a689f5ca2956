"""What a mission is doing now (services.messages.Activity), told on the bus only when it
changes, and cheaply: a mission at an infinite real-time factor waits for the check of nearly
every block for a few milliseconds, and an event a block would cost every listener (the API
stores each) far more than the flight. So a wait is told only once it has lasted SHOWN_AFTER,
and a mission tells at most one change every GAP; what changed meanwhile is told when the gap
is over (the latest activity, if it still differs from the one told). Pure: the clock and the
publisher are given."""

from __future__ import annotations

import time
from collections.abc import Callable

from services.messages import Activity

SHOWN_AFTER = 1.0  # s a wait lasts before it is told (a shorter one is part of flying)
GAP = 2.0  # s at least between two activity events of a mission

Tell = Callable[[Activity, str, float | None], None]  # (activity, detail, sim_time)


class Activities:
    """One mission's. `now(activity, ...)` when it starts doing something else (or says more
    of it), `tick()` while it goes on: either tells it when it is due."""

    def __init__(self, tell: Tell = lambda _a, _d, _t: None, told: Activity = "flying",
                 clock: Callable[[], float] = time.monotonic,
                 shown_after: float = SHOWN_AFTER, gap: float = GAP) -> None:
        self.tell, self.clock = tell, clock
        self.shown_after, self.gap = shown_after, gap
        self.told: Activity = told  # what listeners know (the running event said `flying`)
        self.current: Activity = told
        self.detail, self.sim_time = "", None  # of the current activity
        self.since = self.told_at = clock()

    def now(self, activity: Activity, detail: str = "", sim_time: float | None = None) -> None:
        if activity != self.current:
            self.current, self.since = activity, self.clock()
        self.detail, self.sim_time = detail, sim_time
        self.tick()

    def tick(self) -> None:
        if self.current == self.told:
            return
        t = self.clock()
        if self.current != "flying" and t - self.since < self.shown_after:
            return
        if t - self.told_at < self.gap:
            return
        self.told, self.told_at = self.current, t
        self.tell(self.current, self.detail, self.sim_time)
