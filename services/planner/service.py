"""The planner service: MissionSpec in (…/spec), Plan out (…/plan), events on the way.

A spec is acknowledged with `accepted` (or ended `failed`/`invalid`). Submitters publish a
spec again until they see the acknowledgement, so the same spec may come more than once: while
its mission runs, a repeat is acknowledged again and not planned twice.
"""

from __future__ import annotations

import hashlib
import threading
from collections import OrderedDict

from services.bus import Bus, Received
from services.bus.runner import Service, log
from services.messages import (
    TERMINAL,
    DecodeError,
    MissionEvent,
    MissionFileError,
    MissionSpec,
    decode,
)

from .plan import accepted_event, failed_event, plan_mission, planned_event

IN_FLIGHT_MEMORY = 4096  # missions remembered until their terminal event


class PlannerService(Service):
    name = "planner"

    def __init__(self, bus: Bus, stop: threading.Event, instance: str | None = None) -> None:
        super().__init__(bus, stop, instance)
        self.inbox = bus.subscribe(bus.keys.all_missions("spec"))
        bus.subscribe(bus.keys.all_missions("events"), self.inbox)
        self.in_flight: OrderedDict[str, str] = OrderedDict()  # mission id -> spec digest

    def run(self) -> None:
        while not self.stop.is_set():
            item = self.inbox.get(timeout=0.2)
            if item is None:
                continue
            try:
                self.handle(item)
            except Exception as err:  # noqa: BLE001 - a bug must not take the service down
                log(self.name, f"{item.key}: {err!r}")

    def handle(self, item: Received) -> None:
        parsed = self.bus.keys.parse_mission(item.key)
        if parsed is None:
            return
        mission_id, topic = parsed
        if topic == "events":
            self.on_event(mission_id, item.payload)
            return
        digest = hashlib.sha256(item.payload).hexdigest()
        if self.in_flight.get(mission_id) == digest:  # a submitter's retry: acknowledge again
            self.bus.put(self.bus.keys.mission(mission_id, "events"), accepted_event(mission_id, self.me))
            return
        try:
            spec = decode_spec(item.payload, mission_id)
        except MissionFileError as err:
            self.bus.put(self.bus.keys.mission(mission_id, "events"), failed_event(mission_id, err, self.me))
            return
        self.in_flight[mission_id] = digest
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
        self.bus.put(events, planned_event(plan, self.me))

    def on_event(self, mission_id: str, payload: bytes) -> None:
        try:
            e = decode(MissionEvent, payload)
        except DecodeError:
            return
        if e.kind in TERMINAL:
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
