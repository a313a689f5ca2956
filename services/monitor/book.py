"""Which service holds which mission, and which missions must end because their holder died.

Pure: fed events and liveliness changes, it answers with the missions to fail.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from services.messages import TERMINAL, MissionEvent

# Events of different services can arrive out of order (the planner's `planned` after the
# kinematics' `running`): a mission never steps back. Other kinds (warnings) change nothing.
RANK = {"accepted": 0, "planned": 1, "queued": 2, "running": 3}
# A `claimed` event holds the mission for the planner (like `accepted`) and the kinematics
# (like `queued`: it flies next); the other services' claims hold nothing here.
CLAIM_RANK = {"planner": 0, "kinematics": 2}
RETRY_WAIT = 2.0  # s for another kinematics instance to claim the next attempt


@dataclass
class Mission:
    mission_id: str
    kind: str
    holder: str  # "service/instance" of the last event
    since: float  # monotonic time of the last event
    sim_time: float | None = None
    attempt: int = 1
    attempts: int = 1  # 1 + the spec's retries
    retry_by: float | None = None  # its holder died: another must claim the next attempt by then
    rank: int = 0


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
    dead: set[str] = field(default_factory=set)  # instances seen dying: a late event holds nothing

    def on_event(self, e: MissionEvent, now: float) -> None:
        if e.kind in TERMINAL:
            self.missions.pop(e.mission_id, None)
            self.finished.add(e.mission_id)
            return
        if e.mission_id in self.finished and e.kind == "accepted":
            self.finished.discard(e.mission_id)  # the same id submitted again
        if e.mission_id in self.finished:
            return
        rank = CLAIM_RANK.get(e.service.partition("/")[0]) if e.kind == "claimed" else RANK.get(e.kind)
        if rank is None or e.service in self.dead:
            return
        known = self.missions.get(e.mission_id)
        # An event that says no attempt (queued, say) is of the attempt known.
        attempt = e.attempt or (known.attempt if known is not None else 1)
        attempts = e.attempts or (known.attempts if known is not None else 1)
        retry = known is not None and attempt > known.attempt  # a new attempt starts afresh
        if known is not None and not retry and (attempt < known.attempt or rank < known.rank):
            return
        self.missions[e.mission_id] = Mission(e.mission_id, e.kind, e.service, now, e.sim_time,
                                              attempt, attempts, rank=rank)

    def on_liveliness(self, service: str, instance: str, alive: bool,
                      now: float = 0.0) -> list[Verdict]:
        who = f"{service}/{instance}"
        if alive:
            self.alive.add(who)
            self.dead.discard(who)
            return []
        self.alive.discard(who)
        self.dead.add(who)
        out = []
        for m in list(self.missions.values()):
            # A planned mission is held by the planner only until a kinematics takes it.
            if m.holder != who or m.kind == "planned" or m.retry_by is not None:
                continue
            if service == "kinematics" and m.attempt < m.attempts:
                m.retry_by = now + RETRY_WAIT  # another instance flies it again from the start
                continue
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
            elif m.retry_by is not None and now > m.retry_by:
                out.append(Verdict(m.mission_id, "service-lost", f"{m.holder} was lost on attempt "
                                   f"{m.attempt} of {m.attempts} and no other kinematics instance "
                                   f"took attempt {m.attempt + 1} within {RETRY_WAIT:g} s",
                                   m.sim_time))
                self._end(m.mission_id)
        return out

    def _end(self, mission_id: str) -> None:
        self.missions.pop(mission_id, None)
        self.finished.add(mission_id)
