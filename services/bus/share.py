"""A service instance's share of the missions, on the bus: services.bus.assign's Assigner fed
with the liveliness of the service's instances, their withdrawals (Keys.withdrawn) and the
`claimed` and `released` events it hears, and the claims and releases it makes published as
events. Used by planner, kinematics, collision and recorder; and StartRequests: what a service
that joined a mission late asks the planner for."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Generic, TypeVar

from services.messages import TERMINAL, DecodeError, MissionEvent, decode

from .assign import Assigner, Decision, Orphan
from .session import Bus, Inbox, Liveliness, Withdrawal

if TYPE_CHECKING:
    from .service import Service


class Share:
    """`forget_on_end`: a mission's claims are dropped at its terminal event (planner,
    kinematics); collision and recorder still receive its messages after it (a verdict, the
    summary: no order across keys), so they keep them (bounded by assign.MEMORY)."""

    def __init__(self, service: Service, inbox: Inbox, forget_on_end: bool = True) -> None:
        self.service = service
        self.forget_on_end = forget_on_end
        self.assigner = Assigner(service.instance, time.monotonic())
        self._back: Callable[[], None] | None = None  # undeclares this instance's withdrawal
        service.bus.watch_services(inbox, service=service.name)
        service.bus.watch_withdrawals(inbox, service=service.name)

    def on_liveliness(self, item: Liveliness | Withdrawal) -> list[Orphan]:
        """Membership of this service (others' liveliness is not ours to follow)."""
        if item.service != self.service.name:
            return []
        if isinstance(item, Withdrawal):
            (self.assigner.withdraw if item.out else self.assigner.rejoin)(item.instance,
                                                                           time.monotonic())
            return []
        if item.alive:
            self.assigner.join(item.instance, time.monotonic())
            return []
        return self.assigner.leave(item.instance, time.monotonic())

    def event(self, payload: bytes) -> MissionEvent | None:
        """A mission's event payload, decoded and taken note of (None if it is none)."""
        try:
            e = decode(MissionEvent, payload)
        except DecodeError:
            return None
        self.on_event(e)
        return e

    def on_event(self, e: MissionEvent) -> None:
        """A claim of one of this service's instances, or a mission's end."""
        if e.kind in TERMINAL:
            if self.forget_on_end:
                self.assigner.forget(e.mission_id)
            return
        service, _, instance = e.service.partition("/")
        if service != self.service.name or not instance:
            return
        if e.kind == "claimed":
            self.assigner.claimed(e.mission_id, instance, e.attempt or 1, e.attempts or 1,
                                  time.monotonic())
        elif e.kind == "released":
            self.assigner.gave_up(e.mission_id, instance)

    # --- giving up -------------------------------------------------------------------------

    @property
    def withdrawn(self) -> bool:
        return self._back is not None

    def withdraw(self) -> None:
        """Take no new mission (this instance cannot do its part): the others rank it for
        none, as soon as its withdrawal's token reaches them. Its claims stand (release them)."""
        if self._back is None:
            self._back = self.service.bus.withdraw(self.service.name, self.service.instance)
            self.assigner.withdraw(self.service.instance, time.monotonic())

    def rejoin(self) -> None:
        """Take missions again."""
        if self._back is not None:
            self._back()
            self._back = None
            self.assigner.rejoin(self.service.instance, time.monotonic())

    def can_hand_over(self, mission_id: str) -> bool:
        """Another live instance, not withdrawn, could take the mission over."""
        return bool(self.assigner.others(mission_id))

    def release(self, mission_id: str, reason: str | None = None, detail: str = "") -> None:
        """Give the mission up: a `released` event, which every instance (this one first)
        honours; the next in the mission's ranking takes it over at its next message."""
        self.assigner.gave_up(mission_id, self.service.instance)
        self.service.publish_event(mission_id, "released", reason=reason, detail=detail)

    def decide(self, mission_id: str, attempts: int = 1) -> Decision:
        """Whether this instance handles the mission; a claim is published on the way (and,
        alone, the answer is GO at once: no settle time)."""
        now = time.monotonic()
        decision = self.assigner.decide(mission_id, now)
        if decision is Decision.CLAIM:
            attempt = self.assigner.attempt(mission_id)
            self.assigner.claimed(mission_id, self.service.instance, attempt, attempts, now)
            self.service.publish_event(mission_id, "claimed", attempt=attempt, attempts=attempts,
                                       detail=f"attempt {attempt} of {attempts}" if attempts > 1
                                       else "")
            decision = self.assigner.decide(mission_id, now)
        return decision

    def mine(self, mission_id: str) -> bool:
        """GO, as a yes or no (for the services that decide per message)."""
        return self.decide(mission_id) is Decision.GO


T = TypeVar("T")


class Held(Generic[T]):
    """Messages of missions not decided yet (a claim settling), held per mission in order and
    handed to `handle` once the mission is this instance's (dropped if another's). Call
    `settle()` often (each loop turn): a claim settles in assign.SETTLE."""

    def __init__(self, share: Share, handle: Callable[[T], None], latest_only: bool = False) -> None:
        self.share = share
        self.handle = handle
        self.latest_only = latest_only  # a message that replaces the last (a spec sent again)
        self.missions: dict[str, list[T]] = {}

    def __bool__(self) -> bool:
        return bool(self.missions)

    def add(self, mission_id: str, message: T) -> None:
        held = self.missions.setdefault(mission_id, [])
        if self.latest_only:
            held[:] = [message]
        else:
            held.append(message)
        if len(held) == 1:  # decided now unless its claim is settling
            self._decide(mission_id)

    def settle(self) -> None:
        for mission_id in list(self.missions):
            self._decide(mission_id)

    def _decide(self, mission_id: str) -> None:
        decision = self.share.decide(mission_id)
        if decision is Decision.WAIT:
            return
        held = self.missions.pop(mission_id, [])
        if decision is Decision.GO:
            for message in held:
                self.handle(message)


class StartRequests:
    """A service that joins a mission late (it started, or its subscription reached the
    publishers, after the mission's spec and plan went by) asks the planner for them, once a
    mission: the planner answers from what it keeps (its queryable). The answers come into
    `replies` as published messages do."""

    REMEMBERED = 4096  # missions asked about; then the memory starts afresh

    def __init__(self, bus: Bus, replies: Inbox | None = None) -> None:
        self.bus = bus
        self.replies = replies if replies is not None else Inbox()
        self._asked: set[str] = set()

    def ask(self, mission_id: str) -> bool:
        """Ask for the mission's spec and plan, unless asked already; True if asked now."""
        if mission_id in self._asked:
            return False
        if len(self._asked) >= self.REMEMBERED:
            self._asked.clear()
        self._asked.add(mission_id)
        for topic in ("spec", "plan"):
            self.bus.request(self.bus.keys.mission(mission_id, topic), self.replies)
        return True
