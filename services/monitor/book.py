"""Which service holds which mission, and which missions must end because their holder died.

Pure: fed events and liveliness changes, it answers with the missions to fail.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from services.messages import TERMINAL, MissionEvent

# Events of different services can arrive out of order (the planner's `planned` after the
# kinematics' `running`): a mission never steps back. Other kinds (warnings) change nothing.
RANK = {"accepted": 0, "planned": 1, "queued": 2, "running": 3}


@dataclass
class Mission:
    mission_id: str
    kind: str
    holder: str  # "service/instance" of the last event
    since: float  # monotonic time of the last event
    sim_time: float | None = None


@dataclass
class Verdict:
    mission_id: str
    reason: str
    detail: str
    sim_time: float | None


@dataclass
class MissionBook:
    # s a planned mission may wait for a kinematics service (generous: a loaded machine)
    unclaimed_timeout: float = 15.0
    missions: dict[str, Mission] = field(default_factory=dict)
    alive: set[str] = field(default_factory=set)
    finished: set[str] = field(default_factory=set)

    def on_event(self, e: MissionEvent, now: float) -> None:
        if e.kind in TERMINAL:
            self.missions.pop(e.mission_id, None)
            self.finished.add(e.mission_id)
            return
        if e.mission_id in self.finished and e.kind == "accepted":
            self.finished.discard(e.mission_id)  # the same id submitted again
        if e.mission_id in self.finished:
            return
        if e.kind not in RANK:
            return
        known = self.missions.get(e.mission_id)
        if known is not None and RANK[e.kind] < RANK[known.kind]:
            return
        self.missions[e.mission_id] = Mission(e.mission_id, e.kind, e.service, now, e.sim_time)

    def on_liveliness(self, service: str, instance: str, alive: bool) -> list[Verdict]:
        who = f"{service}/{instance}"
        if alive:
            self.alive.add(who)
            return []
        self.alive.discard(who)
        out = []
        for m in list(self.missions.values()):
            # A planned mission is held by the planner only until a kinematics takes it.
            if m.holder == who and m.kind != "planned":
                out.append(Verdict(m.mission_id, "service-lost", f"{service} service lost "
                                   f"({instance})", m.sim_time))
                self._end(m.mission_id)
        return out

    def on_tick(self, now: float) -> list[Verdict]:
        out = []
        for m in list(self.missions.values()):
            if m.kind == "planned" and now - m.since > self.unclaimed_timeout:
                out.append(Verdict(m.mission_id, "service-lost", "no kinematics service took the "
                                   f"planned mission within {self.unclaimed_timeout:g} s", None))
                self._end(m.mission_id)
        return out

    def _end(self, mission_id: str) -> None:
        self.missions.pop(mission_id, None)
        self.finished.add(mission_id)
