"""Whether a mission whose turn has come may fly now: a mission flies checked, so with no
collision service alive it waits (`queued`, activity `waiting-for-checker`) rather than fly
unchecked. Two cases are told apart by what this kinematics instance has seen:

- a collision service was alive before (it crashed and `flyalong up` restarts it, a host is
  rebooting): the mission waits for one, up to CHECKER_WAIT, and only then flies unchecked,
  saying why;
- none was ever seen, GRACE after this instance started (the liveliness of those running
  reaches a new session within milliseconds): this deployment runs none (`flyalong up --only
  planner,kinematics`), and the mission flies at once, unchecked, saying so in its `running`
  event and its verdict.

"Alive" is any collision instance: each mission's owner among several is chosen by rendezvous
hashing over the live ones (services.bus.assign), so whenever one lives, every mission has an
owner; that owner's load is the gate's business (it waits while the check progresses), not a
reason to hold the mission back. Pure: the time is given.
"""

from __future__ import annotations

from dataclasses import dataclass, field

GRACE = 2.0  # s after start before "no collision service seen" means "this deployment has none"
CHECKER_WAIT = 60.0  # s a mission waits for a collision service to come back before it flies


@dataclass(frozen=True)
class Turn:
    fly: bool  # start it now
    unchecked: str = ""  # it flies without a check: why (empty: checked)


WAIT = Turn(False)
CHECKED = Turn(True)


@dataclass
class CheckerWait:
    started: float  # when this kinematics instance started
    grace: float = GRACE
    patience: float = CHECKER_WAIT
    seen: bool = False  # a collision instance was alive at some time
    waiting: dict[str, float] = field(default_factory=dict)  # mission -> since when

    def turn(self, mission_id: str, alive: bool, now: float) -> Turn:
        """May the mission fly now, and is it checked?"""
        if alive:
            self.seen = True
            self.waiting.pop(mission_id, None)
            return CHECKED
        if not self.seen and now - self.started >= self.grace:
            self.waiting.pop(mission_id, None)
            return Turn(True, "no collision service is running")
        since = self.waiting.setdefault(mission_id, now)
        if now - since >= self.patience:  # kept until it starts (forget): asked again, the same
            return Turn(True, f"no collision service came {'back ' if self.seen else ''}"
                        f"within {self.patience:g} s")
        return WAIT

    def forget(self, mission_id: str) -> None:
        self.waiting.pop(mission_id, None)
