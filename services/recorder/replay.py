"""`flyalong replay`: a recording's mission messages put back on the bus, each on its key, at
the pace of their log times (× a speed factor), so every live consumer works on recordings.

The pace is the recording's log timeline (docs/recording.md): for a mission flown at real-time
factor 1 that is the pace it was published at; a mission flown faster is replayed at the pace
of its simulated time. `new_id` rewrites the keys and the mission id inside every payload, so a
replay does not mix with the original. Topics put `aside` (the spec and the plan, while a
planner or a kinematics is on the bus) go to `<prefix>/replays/<id>/<topic>` instead of the
mission's key: no service acts on them there, and the viewer still learns the target and the
planned path.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from pydantic import ValidationError

from services.messages import CHUNK, TOPICS, Keys, encode

from .reading import mission_key, read_all
from .schemas import MODELS


@dataclass(frozen=True)
class Item:
    offset_ns: int  # since the first replayed message
    key: str
    payload: bytes


@dataclass
class Loaded:
    items: list[Item]
    missions: list[str]  # mission ids found (before any rewrite)
    skipped: dict[str, int]  # mission topic -> messages left out
    aside: dict[str, int]  # mission topic -> messages sent on the replay key instead
    complete: bool  # the file had its footer


def rewrite_id(topic: str, payload: bytes, new_id: str) -> bytes:
    """The payload with its mission id replaced (MissionSpec: `id`, the rest: `mission_id`);
    a payload that is no valid message, or one without an id, is returned as it is."""
    model = MODELS[topic]
    name = "id" if topic == "spec" else "mission_id"
    if name not in model.model_fields:
        return payload
    try:
        message = model.model_validate_json(payload)
    except ValidationError:
        return payload
    return encode(message.model_copy(update={name: new_id}))


def load(path: str | Path, prefix: str = "flyalong", new_id: str | None = None,
         skip: frozenset[str] | set[str] = frozenset(),
         aside: frozenset[str] | set[str] = frozenset()) -> Loaded:
    """The messages to replay, in file order, with their keys on this bus's prefix (those of
    the `aside` topics on the replay keys, Keys.replay)."""
    if new_id is not None and not CHUNK.match(new_id):
        raise ValueError(f"--id: {new_id!r} is not a mission id ([a-z0-9][a-z0-9-]*)")
    keys = Keys(prefix)
    messages, info = read_all(path)
    items: list[Item] = []
    missions: list[str] = []
    skipped: dict[str, int] = {}
    put_aside: dict[str, int] = {}
    first: int | None = None
    for m in messages:
        parsed = mission_key(m.topic)
        if parsed is None or parsed[1] not in TOPICS:
            continue  # a Foxglove channel: derived, not something the bus carried
        mission_id, topic = parsed
        if mission_id not in missions:
            missions.append(mission_id)
        if topic in skip:
            skipped[topic] = skipped.get(topic, 0) + 1
            continue
        payload = m.data if new_id is None else rewrite_id(topic, m.data, new_id)
        first = m.log_time if first is None else first
        if topic in aside:
            put_aside[topic] = put_aside.get(topic, 0) + 1
            key = keys.replay(new_id or mission_id, topic)
        else:
            key = keys.mission(new_id or mission_id, topic)
        items.append(Item(m.log_time - first, key, payload))
    return Loaded(items, missions, skipped, put_aside, info.footer)


def run(items: list[Item], publish: Callable[[str, bytes], None], speed: float = 1.0,
        stop: threading.Event | None = None,
        clock: Callable[[], float] = time.monotonic) -> int:
    """Publish every item at offset / speed after the start (speed inf: no waiting). Returns
    how many were published (fewer if stopped)."""
    if not speed > 0:
        raise ValueError("speed must be > 0")
    stop = stop or threading.Event()
    start = clock()
    done = 0
    for item in items:
        if stop.is_set():
            break
        if math.isfinite(speed):
            delay = start + item.offset_ns / 1e9 / speed - clock()
            if delay > 0 and stop.wait(delay):
                break
        publish(item.key, item.payload)
        done += 1
    return done
