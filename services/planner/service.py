"""The planner service: MissionSpec in (…/spec), Plan out (…/plan), events on the way.

A spec is acknowledged with `accepted` (or ended `failed`/`invalid`). Submitters publish a
spec again until they see the acknowledgement, so the same spec may come more than once: while
its mission runs, a repeat is acknowledged again and not planned twice.

While a mission runs the planner also answers queries for its spec and plan (on the same
keys): a service that restarts mid-mission (collision, recorder) asks for what it missed.

With several planners each mission is planned by one (services.bus.share: the instance that
wins it claims it, and acts once its claim has settled); that one also answers its queries.
"""

from __future__ import annotations

import hashlib
import threading
from collections import OrderedDict
from dataclasses import dataclass

from services.bus import Bus
from services.bus.service import Service
from services.bus.share import Held
from services.messages import (
    TERMINAL,
    DecodeError,
    MissionEvent,
    MissionFileError,
    MissionSpec,
    decode,
    encode,
)

from .plan import accepted_event, failed_event, plan_mission, planned_event

IN_FLIGHT_MEMORY = 4096  # missions remembered until their terminal event


@dataclass
class InFlight:
    digest: str  # of the spec's payload: a resend is recognised
    spec: bytes
    plan: bytes | None = None


class PlannerService(Service):
    name = "planner"
    idle_wait = 0.2

    def __init__(self, bus: Bus, stop: threading.Event, instance: str | None = None) -> None:
        super().__init__(bus, stop, instance)
        self.listen("spec", self.take)
        self.listen("events", self.on_event)
        self.answer("spec", self.answer_query)
        self.answer("plan", self.answer_query)
        self.in_flight: OrderedDict[str, InFlight] = OrderedDict()
        self.share_missions()
        # Specs whose claim is settling (or warming up): the latest resend of each.
        self.held: Held[tuple[str, bytes]] = self.hold(lambda m: self.handle(*m), latest_only=True)

    def take(self, mission_id: str, payload: bytes) -> None:
        """Plan the spec if this planner is the mission's (a resend of a spec another
        planner has is not ours: its submitter hears that one's acknowledgement)."""
        self.held.add(mission_id, (mission_id, payload))

    def answer_query(self, query) -> None:
        """A query for the spec or plan of a mission in flight (a restarted service's)."""
        try:
            parsed = self.bus.keys.parse_mission(str(query.key_expr))
            known = self.in_flight.get(parsed[0]) if parsed is not None else None
            payload = None if known is None else known.spec if parsed[1] == "spec" else known.plan
            if payload is not None:
                query.reply(str(query.key_expr), payload)
        finally:
            query.drop()

    def handle(self, mission_id: str, payload: bytes) -> None:
        digest = hashlib.sha256(payload).hexdigest()
        known = self.in_flight.get(mission_id)
        if known is not None and known.digest == digest:  # a submitter's retry: acknowledge again
            self.bus.put(self.bus.keys.mission(mission_id, "events"), accepted_event(mission_id, self.me))
            return
        try:
            spec = decode_spec(payload, mission_id)
        except MissionFileError as err:
            self.bus.put(self.bus.keys.mission(mission_id, "events"), failed_event(mission_id, err, self.me))
            return
        self.in_flight[mission_id] = InFlight(digest, payload)
        while len(self.in_flight) > IN_FLIGHT_MEMORY:
            self.in_flight.popitem(last=False)
        events = self.bus.keys.mission(mission_id, "events")
        self.bus.put(events, accepted_event(mission_id, self.me))
        try:
            _, plan = plan_mission(spec)
        except Exception as err:  # noqa: BLE001 - failure_of: a MissionError's reason, else internal
            self.in_flight.pop(mission_id, None)
            self.bus.put(events, failed_event(mission_id, err, self.me))
            return
        self.put(mission_id, "plan", plan)
        if mission_id in self.in_flight:
            self.in_flight[mission_id].plan = encode(plan)
        self.bus.put(events, planned_event(plan, self.me))

    def on_event(self, mission_id: str, event: MissionEvent) -> None:
        if event.kind in TERMINAL:
            self.in_flight.pop(mission_id, None)


def decode_spec(payload: bytes, mission_id: str) -> MissionSpec:
    """A MissionSpec from a payload, with errors that name the field (MissionFileError)."""
    where = f"spec on missions/{mission_id}"
    try:
        spec = decode(MissionSpec, payload)
    except DecodeError as err:  # names every bad field by its path, as the CLI does for a file
        raise MissionFileError(f"{where}: {err}") from None
    if spec.id != mission_id:
        raise MissionFileError(f"{where}: id: {spec.id!r} does not match the key's {mission_id!r}")
    return spec
