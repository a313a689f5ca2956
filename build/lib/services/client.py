"""Talking to a running Flyalong from the outside: submit a mission, watch the stream."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

from services.bus import Bus, DecodeError, Liveliness, Received, decode
from services.messages import MissionEvent, MissionSpec, MissionSummary, RobotState

REQUIRED = ("planner", "kinematics")


class NotRunning(RuntimeError):
    pass


def wait_for_services(bus: Bus, services: tuple[str, ...] = REQUIRED,
                      timeout: float = 15.0) -> dict[str, list[str]]:
    """Block until each named service has a live token; {service: [instances]}."""
    inbox = bus.watch_services()
    seen: dict[str, set[str]] = {}
    deadline = time.monotonic() + timeout
    while True:
        if all(seen.get(s) for s in services):
            return {s: sorted(i) for s, i in seen.items()}
        left = deadline - time.monotonic()
        if left <= 0:
            missing = [s for s in services if not seen.get(s)]
            raise NotRunning(f"no {', '.join(missing)} service on the bus after {timeout:g} s "
                             "(is `flyalong up` running?)")
        item = inbox.get(timeout=min(left, 0.2))
        if isinstance(item, Liveliness):
            group = seen.setdefault(item.service, set())
            (group.add if item.alive else group.discard)(item.instance)


@dataclass
class Outcome:
    event: MissionEvent  # the terminal event
    summary: MissionSummary | None
    states: int


def submit(bus: Bus, spec: MissionSpec, on_event: Callable[[MissionEvent], None] | None = None,
           on_state: Callable[[RobotState], None] | None = None, timeout: float | None = None,
           wait_services: float = 15.0) -> Outcome:
    """Publish a mission and follow it to its end (completed or failed)."""
    wait_for_services(bus, timeout=wait_services)
    events = bus.subscribe(bus.keys.mission(spec.id, "events"))
    bus.subscribe(bus.keys.mission(spec.id, "summary"), events)
    if on_state is not None:
        bus.subscribe(bus.keys.mission(spec.id, "state"), events)
    time.sleep(0.05)  # let the subscriptions reach the peers before the spec goes out
    bus.put(bus.keys.mission(spec.id, "spec"), spec)
    deadline = None if timeout is None else time.monotonic() + timeout
    summary: MissionSummary | None = None
    terminal: MissionEvent | None = None
    states = 0
    while True:
        if terminal is not None and summary is not None:
            break
        if deadline is not None and time.monotonic() > deadline:
            raise TimeoutError(f"mission {spec.id} did not end within {timeout:g} s")
        # After the terminal event the summary may follow shortly, or never (planning failed).
        item = events.get(timeout=0.5 if terminal is not None else 0.2)
        if item is None:
            if terminal is not None:
                break
            continue
        topic = bus.keys.parse_mission(item.key)
        if topic is None:
            continue
        try:
            if topic[1] == "events":
                e = decode(MissionEvent, item.payload)
                if on_event is not None:
                    on_event(e)
                if e.kind in ("completed", "failed") and terminal is None:
                    terminal = e
            elif topic[1] == "summary":
                summary = decode(MissionSummary, item.payload)
            elif topic[1] == "state":
                states += 1
                if on_state is not None:
                    on_state(decode(RobotState, item.payload))
        except DecodeError:
            continue
    assert terminal is not None
    return Outcome(terminal, summary, states)


def describe_event(e: MissionEvent) -> str:
    t = f" t={e.sim_time:.3f}s" if e.sim_time is not None else ""
    why = f" ({e.reason})" if e.reason else ""
    detail = f": {e.detail}" if e.detail else ""
    return f"{e.mission_id} {e.kind}{why}{t} [{e.service}]{detail}"


def describe_item(bus: Bus, item: Received) -> str | None:
    """One printable line per message seen by `flyalong watch`."""
    parsed = bus.keys.parse_mission(item.key)
    if parsed is None:
        return None
    mission_id, topic = parsed
    try:
        if topic == "events":
            return describe_event(decode(MissionEvent, item.payload))
        if topic == "state":
            s = decode(RobotState, item.payload)
            p = s.ee.position
            b = s.base.position
            return (f"{mission_id} state t={s.t:8.3f} probe=({p[0]:+.4f},{p[1]:+.4f},{p[2]:+.4f}) "
                    f"err={s.err_pos * 1e3:.3g}mm base=({b[0]:+.4f},{b[1]:+.4f},{b[2]:+.4f}) "
                    f"[{s.segment}]")
        if topic == "summary":
            s = decode(MissionSummary, item.payload)
            return f"{mission_id} summary {s.verdict} duration={s.duration:.3f}s " \
                   f"base turned {s.base_rotation_deg:.3f} deg"
        return f"{mission_id} {topic} ({len(item.payload)} bytes)"
    except DecodeError as err:
        return f"{mission_id} {topic}: {err}"
