"""OpenAPI links: what a created resource's id leads to (the operations that take it), so a
client, and schemathesis' stateful run, can follow create -> read, cancel, download."""

from __future__ import annotations


def _ref(path: str, method: str) -> str:
    return "#/paths/" + path.replace("~", "~0").replace("/", "~1") + "/" + method


def links(param: str, *operations: tuple[str, str, str]) -> dict:
    """`{name: link}` for (name, method, path) operations whose `param` is the body's `id`."""
    return {name: {"operationRef": _ref(path, method), "parameters": {param: "$response.body#/id"}}
            for name, method, path in operations}


MISSION_LINKS = links(
    "mission_id",
    ("GetMission", "get", "/missions/{mission_id}"),
    ("CancelMission", "post", "/missions/{mission_id}/cancel"),
    ("FollowMission", "get", "/missions/{mission_id}/events"),
    ("MissionSummary", "get", "/missions/{mission_id}/summary"),
    ("MissionSeries", "get", "/missions/{mission_id}/series"),
    ("MissionRecording", "get", "/missions/{mission_id}/recording"),
    ("MissionStates", "get", "/missions/{mission_id}/states.csv"),
    ("DeleteMission", "delete", "/missions/{mission_id}"),
)
SWEEP_LINKS = links(
    "sweep_id",
    ("GetSweep", "get", "/sweeps/{sweep_id}"),
    ("RerunFailed", "post", "/sweeps/{sweep_id}/rerun-failed"),
)
