"""A mission's status as the API tracks it, driven by the bus's events. Pure: no I/O.

    submitted ─▶ accepted ─▶ queued ─▶ planned ─▶ running ─▶ completed | failed | cancelled

`submitted` is the API's own (in the database, spec on the bus, no answer yet); the rest are
MissionEvent kinds. Beside the status, what a mission not ended is doing now (its `activity`:
queued, waiting-for-checker, flying, waiting-for-check, waiting-for-verdict) is the latest an
event said; an end clears it. Events of different services can arrive out of order (the planner's
`planned` after the kinematics' `running`), so a status never steps back, and the first
terminal event is the outcome: later events are kept in the timeline but change nothing.
The recording's own state (`recording_state`) follows the recorders' events beside it.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, replace
from typing import Literal

from services.messages import MissionEvent

Status = Literal["submitted", "accepted", "queued", "planned", "running", "completed", "failed",
                 "cancelled"]
WAITING: tuple[str, ...] = ("submitted", "accepted", "queued", "planned")
ACTIVE: tuple[str, ...] = (*WAITING, "running")
TERMINAL: tuple[str, ...] = ("completed", "failed", "cancelled")
STATUSES: tuple[str, ...] = (*ACTIVE, *TERMINAL)
RANK = {s: i for i, s in enumerate(ACTIVE)}


@dataclass(frozen=True)
class Progress:
    """What the database holds about where a mission is."""

    status: str
    holder: str | None = None  # "service/instance" of the last event that moved it
    reason: str | None = None
    detail: str = ""
    verdict: str | None = None
    sim_time: float | None = None
    activity: str | None = None  # what it is doing now (MissionEvent.activity), until it ends

    @property
    def terminal(self) -> bool:
        return self.status in TERMINAL


@dataclass(frozen=True)
class Step:
    """What one event does to a mission."""

    progress: Progress
    changed: bool  # the status moved
    started: bool = False  # it began to fly
    ended: bool = False  # it reached its outcome


def advance(current: Progress, event: MissionEvent) -> Step:
    if current.terminal:
        return Step(current, False)
    kind = event.kind
    sim_time = event.sim_time if event.sim_time is not None else current.sim_time
    if kind in TERMINAL:
        verdict = getattr(event, "verdict", None) or current.verdict
        return Step(Progress(kind, event.service, event.reason, event.detail, verdict, sim_time),
                    True, ended=True)
    # The kinematics tells its activity in its own order (the planner's events carry none).
    activity = event.activity or current.activity
    if RANK.get(kind, -1) <= RANK[current.status]:
        # Stale or repeated: remember the newer simulated time and activity, keep the status.
        return Step(Progress(current.status, current.holder, None, current.detail, current.verdict,
                             sim_time, activity), False)
    return Step(Progress(kind, event.service, None, event.detail, current.verdict, sim_time,
                         activity), True, started=kind == "running")


Action = Literal["republish", "follow", "lost"]


def reconcile(progress: Progress, acknowledged: bool, alive: set[str]) -> Action:
    """What to do, after an API restart, with a mission the database says is not over, once
    what the recordings hold has been taken in: publish its spec again (nobody answered it),
    keep following it (its holder lives), or end it `failed: service-lost`."""
    if not acknowledged or progress.status == "submitted":
        return "republish"
    if progress.holder in alive:
        return "follow"
    # A planned mission waits for a kinematics, not for its planner: the monitor gives up on
    # it if none takes it.
    if progress.status == "planned" or progress.holder is None:
        return "follow"
    return "lost"


RecordingStateName = Literal["pending", "recording", "handing-over", "recorded", "not-recorded"]


@dataclass(frozen=True)
class Handover:
    """A recorder gave the mission up (it could not write), for the next one to take over."""

    recorder: str  # "recorder/<instance>" that released it
    wall_time: float
    detail: str


@dataclass(frozen=True)
class RecordingState:
    """Where a mission's recording is, from the recorders' events: `pending` (no recorder has
    claimed it), `recording` (claimed), `handing-over` (released, not yet claimed again),
    `recorded` (its files are closed: artifacts-ready), `not-recorded` (a recorder could not
    write it and none took it over: `reason` says why)."""

    state: RecordingStateName = "pending"
    recorder: str | None = None
    reason: str | None = None
    handovers: tuple[Handover, ...] = ()


def recording_state(events: Iterable[MissionEvent]) -> RecordingState:
    """The recording's state after these events (in their order); the latest word wins: a
    recorder that joins after a `not-recorded` and claims the rest records it from there."""
    r = RecordingState()
    for e in events:
        if not e.service.startswith("recorder/"):
            continue
        if e.kind == "claimed":
            r = replace(r, state="recording", recorder=e.service, reason=None)
        elif e.kind == "released":
            r = replace(r, state="handing-over", recorder=None,
                        handovers=(*r.handovers, Handover(e.service, e.wall_time, e.detail)))
        elif e.kind == "warning" and e.reason == "io":
            r = replace(r, state="not-recorded", recorder=None, reason=e.detail)
        elif e.kind == "artifacts-ready":
            r = replace(r, state="recorded", recorder=e.service, reason=None)
    return r
