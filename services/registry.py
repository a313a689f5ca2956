"""Every service Flyalong runs: its name and where its class is (imported only when it runs).
`flyalong service NAME`, `flyalong up` and the tests read this one list."""

from __future__ import annotations

import importlib

SERVICES: dict[str, str] = {
    "planner": "services.planner.service:PlannerService",
    "kinematics": "services.kinematics.service:KinematicsService",
    "monitor": "services.monitor.service:MonitorService",
    "collision": "services.collision.service:CollisionService",
    "recorder": "services.recorder.service:RecorderService",
    "viewer": "services.viewer.service:ViewerService",
    "api": "services.api.service:ApiService",
    "foxglove": "services.foxglove_live.service:FoxgloveLiveService",
}
# Started by `flyalong up` only when asked (`--foxglove`): a server on a well-known port.
OPTIONAL: tuple[str, ...] = ("foxglove",)
# What `flyalong up` starts by default (and what the tests wait for).
NAMES: tuple[str, ...] = tuple(n for n in SERVICES if n not in OPTIONAL)


def service_class(name: str) -> type:
    module, cls = SERVICES[name].split(":")
    return getattr(importlib.import_module(module), cls)
