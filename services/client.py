"""Talking to a running Flyalong from the outside: submit a mission and follow it, cancel one,
watch the stream."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

from services.bus import Bus, Liveliness, Received
from services.messages import (
    CancelRequest,
    Clearance,
    CollisionSummary,
    DecodeError,
    MissionEvent,
    MissionSpec,
    MissionSummary,
    Plan,
    RobotState,
    acknowledges,
    decode,
    instance_name,
    lines,
    messages_of,
)

REQUIRED = ("planner", "kinematics")
RESEND = 2.0  # s: a spec nobody acknowledged (or a cancel) is published again, the same bytes
# s the summary may lag its terminal event: the kinematics sends it first, on another key (a
# mission that ended before flying, or by another service, has none)
SUMMARY_WAIT = 0.5
# s without a new service's token before a new session (`flyalong submit`'s) takes the bus
# as joined; a session older than JOINED_AGE s knows them all already
JOINED = 0.25
JOINED_AGE = 1.0


class NotRunning(RuntimeError):
    pass


def wait_for_services(bus: Bus, services: tuple[str, ...] = REQUIRED,
                      timeout: float = 15.0, settle: float = 0.0) -> dict[str, list[str]]:
    """Block until each named service has a live token; {service: [instances]}. A session
    that joined less than JOINED_AGE s ago also waits until no token has come for `settle`
    s (the others it learns of as it joins), within `timeout`."""
    inbox = bus.watch_services()
    seen: dict[str, set[str]] = {}
    deadline = time.monotonic() + timeout
    last = time.monotonic()
    while True:
        now = time.monotonic()
        joined = now - bus.opened >= JOINED_AGE or now - last >= settle or now >= deadline
        if all(seen.get(s) for s in services) and joined:
            return {s: sorted(i) for s, i in seen.items()}
        left = deadline - now
        if left <= 0:
            missing = [s for s in services if not seen.get(s)]
            raise NotRunning(f"no {', '.join(missing)} service on the bus after {timeout:g} s "
                             "(is `flyalong up` running?)")
        wait = min(left, 0.2)
        if all(seen.get(s) for s in services):  # only settling now: until it has been quiet
            wait = min(wait, max(settle - (now - last), 0.01))
        item = inbox.get(timeout=wait)
        if isinstance(item, Liveliness):
            group = seen.setdefault(item.service, set())
            (group.add if item.alive else group.discard)(item.instance)
            last = time.monotonic()


@dataclass
class Outcome:
    event: MissionEvent  # the terminal event: the mission's status and verdict
    summary: MissionSummary | None  # None when it ended before flying
    states: int


def submit(bus: Bus, spec: MissionSpec, on_event: Callable[[MissionEvent], None] | None = None,
           on_state: Callable[[RobotState], None] | None = None, timeout: float | None = None,
           wait_services: float = 15.0,
           cancel_when: Callable[[], bool] = lambda: False) -> Outcome:
    """Publish a mission and follow it to its end. The spec goes out again every RESEND s
    until a service acknowledges it (`accepted`, or `failed` for a bad one). When
    `cancel_when()` turns true (Ctrl-C), a cancel is sent and the mission followed to its end."""
    # Every service up, not only the required: a new session learns of them one by one as it
    # joins, and one it does not know yet (a recorder) would miss the spec (the recorder then
    # asks the planner for it when the states come, but its file has it late).
    wait_for_services(bus, timeout=wait_services, settle=JOINED)
    keys = bus.keys
    events = bus.subscribe(keys.mission(spec.id, "events"))
    bus.subscribe(keys.mission(spec.id, "summary"), events)
    if on_state is not None:
        bus.subscribe(keys.mission(spec.id, "state"), events)
    spec_key = keys.mission(spec.id, "spec")
    bus.put(spec_key, spec)
    sent = time.monotonic()
    acknowledged = cancelled = False
    deadline = None if timeout is None else time.monotonic() + timeout
    summary: MissionSummary | None = None
    terminal: MissionEvent | None = None
    terminal_at = 0.0
    states = 0
    while terminal is None or (summary is None and time.monotonic() - terminal_at < SUMMARY_WAIT):
        now = time.monotonic()
        if deadline is not None and now > deadline:
            raise TimeoutError(f"mission {spec.id} did not end within {timeout:g} s")
        # Only with nothing left to read: the answer may be waiting, and a spec sent after the
        # mission's end is a new submission (flown again).
        if not acknowledged and now - sent >= RESEND and events.empty():
            bus.put(spec_key, spec)
            sent = now
        if not cancelled and terminal is None and cancel_when():
            cancel(bus, spec.id, detail="the submitter stopped following it")
            cancelled = True
        item = events.get(timeout=0.1)
        if not isinstance(item, Received):
            continue
        parsed = keys.parse_mission(item.key)
        if parsed is None:
            continue
        try:
            if parsed[1] == "events":
                e = decode(MissionEvent, item.payload)
                acknowledged = acknowledged or acknowledges(e)  # the planner has the spec
                if on_event is not None:
                    on_event(e)
                if e.terminal and terminal is None:
                    terminal, terminal_at = e, time.monotonic()
            elif parsed[1] == "summary":
                summary = decode(MissionSummary, item.payload)
            elif parsed[1] == "state":  # a block of the stream: one state a line
                if on_state is None:
                    states += item.payload.count(b"\n") + 1
                else:
                    for line in lines(item.payload):
                        states += 1
                        on_state(decode(RobotState, line))
        except DecodeError:
            continue
    assert terminal is not None
    return Outcome(terminal, summary, states)


def cancel(bus: Bus, mission_id: str, detail: str = "", by: str | None = None) -> None:
    """Ask for a mission to stop (the kinematics ends it `cancelled`)."""
    bus.put(bus.keys.mission(mission_id, "cancel"),
            CancelRequest(mission_id=mission_id, requested_by=by or f"cli/{instance_name()}",
                          wall_time=time.time(), detail=detail))


def cancel_and_follow(bus: Bus, mission_id: str, detail: str = "",
                      timeout: float = 10.0) -> MissionEvent | None:
    """Cancel a mission and wait for its end (the request goes out again every RESEND s: it
    is idempotent); its terminal event, or None if none came within `timeout` s."""
    wait_for_services(bus, ("kinematics",), timeout=min(timeout, 15.0))
    inbox = bus.subscribe(bus.keys.mission(mission_id, "events"))
    deadline = time.monotonic() + timeout
    sent = 0.0
    while time.monotonic() < deadline:
        if time.monotonic() - sent >= RESEND:
            cancel(bus, mission_id, detail)
            sent = time.monotonic()
        item = inbox.get(timeout=0.1)
        if isinstance(item, Received):
            try:
                e = decode(MissionEvent, item.payload)
            except DecodeError:
                continue
            if e.terminal:
                return e
    return None


def describe_event(e: MissionEvent) -> str:
    t = f" t={e.sim_time:.3f}s" if e.sim_time is not None else ""
    why = f" ({e.reason})" if e.reason else ""
    verdict = f" verdict={e.verdict}" if e.verdict else ""
    detail = f": {e.detail}" if e.detail else ""
    return f"{e.mission_id} {e.kind}{why}{t}{verdict} [{e.service}]{detail}"


def describe_item(bus: Bus, item: Received) -> str | None:
    """One printable line per message seen by `flyalong watch`, whatever its topic."""
    parsed = bus.keys.parse_mission(item.key)
    if parsed is None:
        return None
    mission_id, topic = parsed
    described = [d for message in messages_of(topic, item.payload)  # a block: a line a message
                 if (d := _describe(mission_id, topic, message)) is not None]
    return "\n".join(described) or None


def _describe(mission_id: str, topic: str, payload: bytes) -> str | None:
    try:
        if topic == "events":
            return describe_event(decode(MissionEvent, payload))
        if topic == "state":
            s = decode(RobotState, payload)
            p, b = s.ee.position, s.base.position
            return (f"{mission_id} state t={s.t:8.3f} probe=({p[0]:+.4f},{p[1]:+.4f},{p[2]:+.4f}) "
                    f"err={s.err_pos * 1e3:.3g}mm base=({b[0]:+.4f},{b[1]:+.4f},{b[2]:+.4f}) "
                    f"[{s.segment}]")
        if topic == "clearance":
            c = decode(Clearance, payload)
            flag = " IN CONTACT" if c.in_collision else " below margin" if c.below_margin else ""
            return (f"{mission_id} clearance t={c.t:8.3f} {c.min_distance * 1e3:7.1f} mm "
                    f"{c.closest.a} / {c.closest.b}{flag}")
        if topic == "summary":
            s = decode(MissionSummary, payload)
            return (f"{mission_id} summary {s.status} verdict={s.verdict} duration={s.duration:.3f}s "
                    f"base turned {s.base_rotation_deg:.3f} deg")
        if topic == "verdict":
            from services.simulate import describe_verdict

            return f"{mission_id} {describe_verdict(decode(CollisionSummary, payload))}"
        if topic == "plan":
            plan = decode(Plan, payload)
            return (f"{mission_id} plan {plan.duration:.3f} s, "
                    f"{', '.join(s.label for s in plan.segments)}; robot {plan.robot}")
        if topic == "spec":
            spec = decode(MissionSpec, payload)
            return (f"{mission_id} spec robot {spec.robot}, {len(spec.trajectory)} segments, "
                    f"real-time factor {spec.realtime_factor:g}")
        if topic == "cancel":
            c = decode(CancelRequest, payload)
            return f"{mission_id} cancel requested by {c.requested_by or '?'}" + \
                (f": {c.detail}" if c.detail else "")
        return f"{mission_id} {topic} ({len(payload)} bytes)"
    except DecodeError as err:
        return f"{mission_id} {topic}: {err}"
