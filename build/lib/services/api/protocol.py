"""The wire names the API uses, in one place while the protocol moves into services.messages
(issue 9). TEMPORARY: once services.messages exports them all, import from there and delete this."""

# ruff: noqa: F401
from __future__ import annotations

import time

try:
    from services.messages import (
        TERMINAL,
        CancelRequest,
        DecodeError,
        Keys,
        decode,
        encode,
        format_validation_error,
        mission_event,
        parse_mission_key,
    )
except ImportError:  # before the protocol commit
    from dataclasses import dataclass

    from services.bus.codec import DecodeError, decode, encode
    from services.bus.keys import Keys as _Keys
    from services.messages import MissionEvent
    from services.messages._geometry import Frozen
    from services.messages._loading import format_validation_error

    TERMINAL = ("completed", "failed", "cancelled")

    class CancelRequest(Frozen):  # type: ignore[no-redef]
        mission_id: str
        requested_by: str = ""
        wall_time: float
        detail: str = ""

    @dataclass(frozen=True)
    class Keys(_Keys):  # type: ignore[no-redef]
        def mission(self, mission_id: str, topic: str) -> str:
            if topic == "cancel":
                return f"{self.prefix}/missions/{mission_id}/cancel"
            return super().mission(mission_id, topic)

    def mission_event(mission_id, kind, service, *, reason=None, detail="", sim_time=None,  # type: ignore[no-redef]
                      verdict=None, wall_time=None):
        return MissionEvent(mission_id=mission_id, kind=kind, service=service,
                            wall_time=time.time() if wall_time is None else wall_time,
                            sim_time=sim_time, reason=reason, detail=detail)

    def parse_mission_key(key, prefix=None):  # type: ignore[no-redef]
        parts = key.split("/")
        if len(parts) < 4 or parts[-3] != "missions":
            return None
        if prefix is not None and parts[:-3] != prefix.split("/"):
            return None
        return parts[-2], parts[-1]
