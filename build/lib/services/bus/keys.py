"""The key space, as functions: no key string is written anywhere else.

    <prefix>/missions/<mission_id>/spec        MissionSpec (published once)
    <prefix>/missions/<mission_id>/plan        Plan
    <prefix>/missions/<mission_id>/state       RobotState stream
    <prefix>/missions/<mission_id>/clearance   Clearance stream
    <prefix>/missions/<mission_id>/events      MissionEvent from any service
    <prefix>/missions/<mission_id>/summary     MissionSummary (at the end)
    <prefix>/missions/<mission_id>/verdict     CollisionSummary (at the end)
    <prefix>/services/<service>/<instance>     liveliness token of each running service
"""

from __future__ import annotations

import re
from dataclasses import dataclass

CHUNK = re.compile(r"^[a-z0-9][a-z0-9-]*$")
TOPICS = ("spec", "plan", "state", "clearance", "events", "summary", "verdict")


def topic_models() -> dict:
    """The message model of each mission topic: what a payload on that key decodes to."""
    from services.messages import (
        Clearance,
        CollisionSummary,
        MissionEvent,
        MissionSpec,
        MissionSummary,
        Plan,
        RobotState,
    )

    return {"spec": MissionSpec, "plan": Plan, "state": RobotState, "clearance": Clearance,
            "events": MissionEvent, "summary": MissionSummary, "verdict": CollisionSummary}


@dataclass(frozen=True)
class Keys:
    prefix: str = "flyalong"

    def mission(self, mission_id: str, topic: str) -> str:
        if topic not in TOPICS:
            raise ValueError(f"unknown topic {topic!r}")
        return f"{self.prefix}/missions/{mission_id}/{topic}"

    def all_missions(self, topic: str = "*") -> str:
        """Every mission's `topic` (or every topic: `**` under missions)."""
        if topic == "**":
            return f"{self.prefix}/missions/**"
        return f"{self.prefix}/missions/*/{topic}"

    def one_mission(self, mission_id: str) -> str:
        """Every topic of one mission."""
        return f"{self.prefix}/missions/{mission_id}/**"

    def service(self, service: str, instance: str) -> str:
        return f"{self.prefix}/services/{service}/{instance}"

    def all_services(self, service: str = "*") -> str:
        return f"{self.prefix}/services/{service}/*"

    def parse_mission(self, key: str) -> tuple[str, str] | None:
        """(mission_id, topic) of a mission key, None if it is not one."""
        parts = key.split("/")
        head = self.prefix.split("/")
        if parts[: len(head)] != head or len(parts) != len(head) + 3 or parts[len(head)] != "missions":
            return None
        mission_id, topic = parts[len(head) + 1], parts[len(head) + 2]
        return (mission_id, topic) if topic in TOPICS else None

    def parse_service(self, key: str) -> tuple[str, str] | None:
        parts = key.split("/")
        head = self.prefix.split("/")
        if parts[: len(head)] != head or len(parts) != len(head) + 3 or parts[len(head)] != "services":
            return None
        return parts[len(head) + 1], parts[len(head) + 2]
