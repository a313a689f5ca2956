"""The wire format: the key space, which message each mission topic carries, and the JSON codec.

The same bytes travel on Zenoh, sit in MCAP recordings and are served over REST.

    <prefix>/missions/<mission_id>/spec        MissionSpec (published once)
    <prefix>/missions/<mission_id>/plan        Plan (self-contained: all the kinematics needs)
    <prefix>/missions/<mission_id>/state       RobotState stream (one or more a payload, a line each)
    <prefix>/missions/<mission_id>/clearance   Clearance stream (likewise)
    <prefix>/missions/<mission_id>/verdict     CollisionSummary (the collision check's finding)
    <prefix>/missions/<mission_id>/summary     MissionSummary (the outcome, at the end)
    <prefix>/missions/<mission_id>/events      MissionEvent from any service
    <prefix>/missions/<mission_id>/cancel      CancelRequest (from anyone)
    <prefix>/missions/<mission_id>/coverage    CoverageUpdate (looks per region sample, ~2 Hz)
    <prefix>/services/<service>/<instance>     liveliness token of each running service
    <prefix>/replays/<mission_id>/<topic>      a replay's spec and plan, for viewers only
    <prefix>/gate/<mission_id>/state           states to be checked (kinematics -> collision)
    <prefix>/gate/<mission_id>/clearance       their Clearances (collision -> kinematics)
    <prefix>/gate/<mission_id>/progress        CheckProgress: the check is behind, not stuck
"""

from __future__ import annotations

import os
import re
import socket
from dataclasses import dataclass
from typing import TypeVar

from pydantic import BaseModel, ValidationError

from ._coverage_update import CoverageUpdate
from ._loading import format_validation_error
from ._mission import MissionSpec
from ._stream import (
    CancelRequest,
    CheckProgress,
    Clearance,
    CollisionSummary,
    MissionEvent,
    MissionSummary,
    Plan,
    RobotState,
)

M = TypeVar("M", bound=BaseModel)
ENCODING = "application/json"
CHUNK = re.compile(r"^[a-z0-9][a-z0-9-]*$")
# A registered model's name (one folder of a models directory) and a content digest.
MODEL_NAME = re.compile(r"^[a-z0-9][a-z0-9_-]{0,63}$")
DIGEST = re.compile(r"^[0-9a-f]{64}$")

# The message of each mission topic, in the order recordings register their channels.
TOPIC_MODELS: dict[str, type[BaseModel]] = {
    "spec": MissionSpec, "plan": Plan, "state": RobotState, "clearance": Clearance,
    "events": MissionEvent, "summary": MissionSummary, "verdict": CollisionSummary,
    "cancel": CancelRequest, "coverage": CoverageUpdate,
}
TOPICS = tuple(TOPIC_MODELS)
# Topics whose payload is one or more messages, one per line (a block of the stream: JSON from
# the serializer has no raw newline in it), so that a fast mission is not one bus message per
# state for every listener. A recording still holds one message per state.
STREAMED = frozenset({"state", "clearance"})
# The gate's own topics (Keys.gate): the states to check and their Clearances (streamed), and
# the collision service's word that it is behind but working (docs/keyspace.md, The gate).
GATE_MODELS: dict[str, type[BaseModel]] = {"state": RobotState, "clearance": Clearance,
                                           "progress": CheckProgress}


def lines(payload: bytes) -> list[bytes]:
    """The messages of a STREAMED topic's payload (one for a payload without a newline):
    `payload.split(b"\n")`, the same list. (bytes.split looks at every byte in a loop of its
    own; find is memchr: 0.7 against 1.2 us a state line here, alone or in a block.)"""
    find = payload.find
    end = find(b"\n")
    if end < 0:
        return [payload]
    out = []
    start = 0
    while end >= 0:
        out.append(payload[start:end])
        start = end + 1
        end = find(b"\n", start)
    out.append(payload[start:])
    return out


def messages_of(topic: str, payload: bytes) -> list[bytes]:
    """The messages one payload on `topic` carries: a STREAMED topic's lines (a block of the
    stream), else the payload itself (one message, whatever it holds)."""
    return lines(payload) if topic in STREAMED else [payload]


class DecodeError(ValueError):
    """A payload that is not a valid message; the text names the bad fields."""


def encode(message: BaseModel) -> bytes:
    """`message.model_dump_json().encode()`: the serializer's bytes as they are (model_dump_json
    decodes them to a str, which was then encoded back)."""
    return message.__pydantic_serializer__.to_json(message)


def decode(model: type[M], payload: bytes) -> M:
    try:
        return model.model_validate_json(payload)
    except ValidationError as err:
        bad_json = [e for e in err.errors() if e["type"] == "json_invalid"]
        if bad_json:
            why = bad_json[0]["msg"].removeprefix("Invalid JSON: ")
            raise DecodeError(f"not valid JSON: {why}") from None
        lines = format_validation_error(err)
        raise DecodeError(f"not a valid {model.__name__}: " + "; ".join(lines)) from None
    except (ValueError, RecursionError) as err:  # pydantic-core's own limits (depth, size)
        raise DecodeError(f"not a valid {model.__name__}: {err}") from None


def instance_name() -> str:
    """This process as a key chunk ([a-z0-9-]): host-pid."""
    host = re.sub(r"[^a-z0-9-]+", "-", socket.gethostname().lower()).strip("-") or "host"
    return f"{host}-{os.getpid()}"


def parse_mission_key(key: str, prefix: str | None = None) -> tuple[str, str] | None:
    """(mission_id, topic) of `<prefix>/missions/<id>/<topic>`, None if `key` is none.
    With `prefix` None any prefix is accepted (a recording's channel topics)."""
    parts = key.split("/")
    if len(parts) < 4 or parts[-3] != "missions" or parts[-1] not in TOPIC_MODELS:
        return None
    if prefix is not None and parts[:-3] != prefix.split("/"):
        return None
    if not parts[0] or not CHUNK.match(parts[-2]):
        return None
    return parts[-2], parts[-1]


@dataclass(frozen=True)
class Keys:
    """The key space, as functions: no key string is written anywhere else."""

    prefix: str = "flyalong"

    def mission(self, mission_id: str, topic: str) -> str:
        if topic not in TOPIC_MODELS:
            raise ValueError(f"unknown topic {topic!r}")
        if not CHUNK.match(mission_id):
            raise ValueError(f"mission id {mission_id!r} is not a key chunk ([a-z0-9-])")
        return f"{self.prefix}/missions/{mission_id}/{topic}"

    def all_missions(self, topic: str = "*") -> str:
        """Every mission's `topic` (or every topic: `**` under missions)."""
        if topic == "**":
            return f"{self.prefix}/missions/**"
        return f"{self.prefix}/missions/*/{topic}"

    def one_mission(self, mission_id: str) -> str:
        """Every topic of one mission."""
        return f"{self.prefix}/missions/{mission_id}/**"

    def replay(self, mission_id: str, topic: str) -> str:
        """Where `flyalong replay` puts a recording's spec and plan while a planner or a
        kinematics is on the bus: outside `missions/`, so that no service acts on them (a replay
        never flies a mission again), where the viewer reads them."""
        return self.mission(mission_id, topic).replace(f"{self.prefix}/missions/",
                                                      f"{self.prefix}/replays/", 1)

    def all_replays(self, topic: str = "*") -> str:
        return f"{self.prefix}/replays/*/{topic}"

    def parse_replay(self, key: str) -> tuple[str, str] | None:
        """(mission_id, topic) of a replay key under this prefix, None if it is not one."""
        head = f"{self.prefix}/replays/"
        if not key.startswith(head):
            return None
        return parse_mission_key(f"{self.prefix}/missions/{key[len(head):]}", self.prefix)

    def gate(self, mission_id: str, topic: str) -> str:
        """The collision check's own keys (docs/keyspace.md, The gate): the states a mission is
        about to send go to the check on `gate/<id>/state`, their Clearances come back on
        `gate/<id>/clearance`, before either is published on the mission's keys. Outside
        `missions/`, so that nobody else sees a state that may never fly. `gate/<id>/progress`:
        the collision service is behind on it, but working (CheckProgress)."""
        if topic not in GATE_MODELS:
            raise ValueError(f"gate topics are {sorted(GATE_MODELS)}, not {topic!r}")
        if not CHUNK.match(mission_id):
            raise ValueError(f"mission id {mission_id!r} is not a key chunk ([a-z0-9-])")
        return f"{self.prefix}/gate/{mission_id}/{topic}"

    def all_gates(self, topic: str) -> str:
        return f"{self.prefix}/gate/*/{topic}"

    def parse_gate(self, key: str) -> tuple[str, str] | None:
        """(mission_id, topic) of a gate key under this prefix, None if it is not one."""
        head = f"{self.prefix}/gate/"
        if not key.startswith(head):
            return None
        mission_id, slash, topic = key[len(head):].partition("/")
        if not slash or topic not in GATE_MODELS or not CHUNK.match(mission_id):
            return None
        return mission_id, topic

    def service(self, service: str, instance: str) -> str:
        return f"{self.prefix}/services/{service}/{instance}"

    def withdrawn(self, service: str, instance: str) -> str:
        """The liveliness token an instance declares while it is out of its service's share
        of the missions (a recorder that cannot write): the others rank it for none."""
        return f"{self.prefix}/withdrawn/{service}/{instance}"

    def all_withdrawn(self, service: str = "*") -> str:
        return f"{self.prefix}/withdrawn/{service}/*"

    def model(self, name: str, digest: str) -> str:
        """A robot or target model's files, by name and content digest (docs/keyspace.md,
        Models): queried by a host that lacks them, answered by every process that holds them."""
        if not MODEL_NAME.match(name) or not DIGEST.match(digest):
            raise ValueError(f"model {name!r} @ {digest!r}: a key needs a model name and a digest")
        return f"{self.prefix}/models/{name}/{digest}"

    def all_models(self) -> str:
        return f"{self.prefix}/models/*/*"

    def parse_model(self, key: str) -> tuple[str, str] | None:
        """(name, digest) of a model key under this prefix, None if it is not one."""
        head = f"{self.prefix}/models/"
        if not key.startswith(head):
            return None
        parts = key[len(head):].split("/")
        if len(parts) != 2 or not MODEL_NAME.match(parts[0]) or not DIGEST.match(parts[1]):
            return None
        return parts[0], parts[1]

    def all_services(self, service: str = "*") -> str:
        return f"{self.prefix}/services/{service}/*"

    def parse_mission(self, key: str) -> tuple[str, str] | None:
        """(mission_id, topic) of a mission key under this prefix, None if it is not one."""
        return parse_mission_key(key, self.prefix)

    def parse_service(self, key: str, space: str = "services") -> tuple[str, str] | None:
        """(service, instance) of a liveliness key (`space`: services, or withdrawn)."""
        parts = key.split("/")
        head = self.prefix.split("/")
        if parts[: len(head)] != head or len(parts) != len(head) + 3 or parts[len(head)] != space:
            return None
        return parts[len(head) + 1], parts[len(head) + 2]
