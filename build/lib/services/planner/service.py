"""The planner service: MissionSpec in (…/spec), Plan out (…/plan), events on the way."""

from __future__ import annotations

import json
import threading

from services.bus import Bus, Received
from services.bus.runner import Service, log
from services.messages import MissionFileError, MissionSpec, parse_mission
from services.robot import RobotModelError, load_robot

from .plan import PlanningError, build_plan


class PlannerService(Service):
    name = "planner"

    def __init__(self, bus: Bus, stop: threading.Event, instance: str | None = None) -> None:
        super().__init__(bus, stop, instance)
        self.inbox = bus.subscribe(bus.keys.all_missions("spec"))

    def run(self) -> None:
        while not self.stop.is_set():
            item = self.inbox.get(timeout=0.2)
            if item is not None:
                self.handle(item)

    def handle(self, item: Received) -> None:
        parsed = self.bus.keys.parse_mission(item.key)
        if parsed is None:
            return
        mission_id = parsed[0]
        try:
            spec = decode_spec(item.payload, mission_id)
        except MissionFileError as err:
            self.publish_event(mission_id, "failed", reason="invalid", detail=str(err))
            return
        self.publish_event(mission_id, "accepted")
        try:
            robot = load_robot(spec.robot, spec.ee_frame)
            plan = build_plan(spec, robot)
        except RobotModelError as err:
            self.publish_event(mission_id, "failed", reason="invalid", detail=f"robot: {err}")
            return
        except PlanningError as err:
            self.publish_event(mission_id, "failed", reason=err.reason, detail=err.detail)
            return
        except Exception as err:  # a bug must not take the service down with it
            log(self.name, f"{mission_id}: planning crashed: {err!r}")
            self.publish_event(mission_id, "failed", reason="internal", detail=repr(err))
            return
        self.put(mission_id, "plan", plan)
        self.publish_event(mission_id, "planned", detail=f"{plan.duration:.3f} s, "
                           f"{len(plan.segments)} segments")


def decode_spec(payload: bytes, mission_id: str) -> MissionSpec:
    """A MissionSpec from a payload, with errors that name the field (MissionFileError)."""
    where = f"spec on missions/{mission_id}"
    try:
        data = json.loads(payload)
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise MissionFileError(f"{where}: not valid JSON: {err}") from None
    spec = parse_mission(data, where)
    if spec.id != mission_id:
        raise MissionFileError(f"{where}: id: {spec.id!r} does not match the key's {mission_id!r}")
    return spec
