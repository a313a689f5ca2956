"""A network partition across hosts in the middle of a mission (docs/reliability.md): compose's
topology in network namespaces (tests/support/hosts.py), one host's link cut at the switch for
5 s while the mission flies, then healed. Whatever the cut does to the flight, the mission
reaches a terminal status (it never hangs), that outcome is one truth across the bus, the API
and the recording, a `safe` verdict has every state flown checked, and an `unchecked` or a
`failed` says why."""

from __future__ import annotations

import secrets
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import httpx
import pytest

from services.bus import Bus, BusConfig, Received
from services.messages import MissionEvent, MissionSummary, RobotState, decode
from services.recorder.catalog import listing
from tests.support.hosts import Network
from tests.support.missions import short_paper
from tests.support.system import one_per_message, scratch
from tests.support.waits import until

pytestmark = pytest.mark.system

# s of the mission's simulated time flown when the cut comes
CUT_AT = 4.0
# Paced, the short paper mission (24.5 s simulated) flies for ~16 s: the cut falls well
# inside it, and the flight goes on for seconds after the heal.
RTF = 1.5
# s from the cut's end to the terminal event before the mission counts as hung: the rest of
# the flight, the gate's and the verdict's waits, a session timed out and back, on a loaded
# shared machine
ENDS_WITHIN = 90.0
LEASE = 10.0  # s: Zenoh's default lease; a cut this long closes the host's session
API_PORT = 8000
# (host cut off, for how long): 5 s, within the lease (TCP holds what is sent meanwhile and
# delivers it after the heal), for the flying host, the checker and the ground; and the
# flying host beyond the lease (its session closed and reopened by Zenoh)
CASES = [("kinematics", 5.0), ("collision", 5.0), ("ground", 5.0), ("kinematics", 12.0)]


@dataclass
class Ground:
    """The ground host's API (HTTP, its token) and the recorder's folder."""

    url: str
    token: str
    recordings: Path


@pytest.fixture(scope="module")
def network() -> Iterator[tuple[Network, Ground]]:
    net = Network(station=True)
    data = Path(scratch("flyalong-partition-", net))
    ground = Ground(f"http://{net.addr['ground']}:{API_PORT}", secrets.token_hex(16),
                    data / "recordings")
    try:
        net.up()
        router = net.spawn("router", "router", "--listen", f"tcp/{net.addr['router']}:7447")
        router.out.wait_for("zenoh router listening", 60)
        for service in ("planner", "kinematics", "monitor", "collision"):
            net.spawn(service, "service", service)
        on_ground = {"FLYALONG_DATA": str(data), "FLYALONG_RECORDINGS": str(ground.recordings),
                     "FLYALONG_API_HOST": net.addr["ground"], "FLYALONG_API_PORT": str(API_PORT),
                     "FLYALONG_API_TOKEN": ground.token}
        for service in ("api", "recorder"):
            net.spawn("ground", "service", service, **on_ground)
        for p in net.procs[1:]:  # each a client of the router: running once connected to it
            p.out.wait_for("running as", 60)
        yield net, ground
    finally:
        net.down()


@dataclass
class Seen:
    """A mission as the test's own session on the network (the station) saw it."""

    mission_id: str
    terminals: list[MissionEvent] = field(default_factory=list)  # in the order they came
    ended_at: float | None = None  # monotonic time of the first
    summary: MissionSummary | None = None
    states: int = 0  # states received
    last_t: float = 0.0  # simulated time of the last state received
    heard: dict[str, list[float]] = field(default_factory=dict)  # stream -> arrival times

    def take(self, items: list) -> None:
        now = time.monotonic()
        for item in items:
            parsed = item.key.split("/")
            if parsed[-2] != self.mission_id:
                continue
            self.heard.setdefault(f"{parsed[-3]}/{parsed[-1]}", []).append(now)
        for item in one_per_message(items):
            if f"/missions/{self.mission_id}/" not in item.key:
                continue
            topic = item.key.rsplit("/", 1)[-1]
            if topic == "state":
                self.states += 1
                self.last_t = decode(RobotState, item.payload).t
            elif topic == "summary":
                self.summary = decode(MissionSummary, item.payload)
            elif topic == "events" and (e := decode(MissionEvent, item.payload)).terminal:
                self.terminals.append(e)
                self.ended_at = self.ended_at or now

    @property
    def terminal(self) -> MissionEvent | None:
        return self.terminals[0] if self.terminals else None

    def longest_silence(self, stream: str, start: float, end: float) -> float:
        """s of the longest stretch of [start, end] with nothing of `stream` arriving."""
        times = [start, *(t for t in self.heard.get(stream, []) if start < t < end), end]
        return max(b - a for a, b in zip(times, times[1:], strict=False))


def drain(box, seen: Seen, wait: float = 0.2) -> None:
    """What has come into the station's inbox, waiting up to `wait` s for the first item."""
    items = []
    item = box.get(timeout=wait)
    while isinstance(item, Received):
        items.append(item)
        item = None if box.empty() else box.get(timeout=0)
    seen.take(items)


def recording_of(ground: Ground, mid: str):
    entries = [e for e in listing(ground.recordings) if e.mission_id == mid]
    return entries[0] if len(entries) == 1 and entries[0].status != "unfinished" else None


def reachable(url: str) -> bool:
    try:
        return httpx.get(f"{url}/health", timeout=1.0).status_code == 200
    except httpx.HTTPError:
        return False


def log_of(net: Network, service: str) -> str:
    p = next(p for p in net.procs if p.proc.args[-1] == service)
    return p.out.text()


@pytest.mark.parametrize(("host", "seconds"), CASES, ids=[f"{h}-{s:g}s" for h, s in CASES])
def test_a_host_cut_off_mid_mission(network, paper_spec, host, seconds):
    net, ground = network
    doc = short_paper(paper_spec).model_dump(mode="json", exclude_none=True)
    del doc["id"]
    doc["realtime_factor"] = RTF
    config = BusConfig(mode="client", listen=(), connect=(f"tcp/{net.addr['router']}:7447",))
    headers = {"Authorization": f"Bearer {ground.token}"}
    with Bus(config) as bus, httpx.Client(base_url=ground.url, headers=headers, timeout=30) as http:
        box = bus.subscribe(bus.keys.all_missions("*"))
        bus.subscribe(bus.keys.all_gates("clearance"), box)
        r = http.post("/missions", json=doc)
        assert r.status_code == 202, r.text
        seen = Seen(r.json()["id"])
        mid = seen.mission_id

        def flying() -> bool:
            drain(box, seen)
            assert seen.terminal is None, f"{mid} ended before the cut: {seen.terminal}"
            return seen.last_t >= CUT_AT

        until(flying, 60, f"{mid} flying {CUT_AT:g} s into its mission", poll=0)
        ground_reached = []
        with net.partitioned(host) as cut:
            while time.monotonic() < cut + seconds:
                drain(box, seen)
                if host == "ground" and len(ground_reached) < 3:
                    ground_reached.append(reachable(ground.url))
        healed = time.monotonic()

        def ended() -> bool:
            drain(box, seen)
            return seen.terminal is not None

        until(ended, ENDS_WITHIN, f"the terminal event of {mid} after {host} was cut off "
              f"{seconds:g} s and healed", poll=0)
        e = seen.terminal
        assert e is not None and seen.ended_at is not None
        if seconds > LEASE and host == "kinematics":
            # Its session closed: the monitor ended the mission meanwhile, which the kinematics
            # never heard; it ends the flight the same way itself once it is back on the bus.
            until(lambda: drain(box, seen) or any(t.service.startswith("kinematics/")
                                                  for t in seen.terminals),
                  ENDS_WITHIN, f"the kinematics' own end of {mid}, once back", poll=0)
        # The API and the recorder: the outcome the bus carried (the ground host may have
        # missed part of the mission while cut off, never its end).
        api = until(lambda: (m := http.get(f"/missions/{mid}").json())["status"] == e.kind and m,
                    30, f"the API's {mid} {e.kind}")
        entry = until(lambda: recording_of(ground, mid), 30, f"the recording of {mid} finished")
        summary = seen.summary or (MissionSummary.model_validate(api["summary"])
                                   if api.get("summary") else None)

    c = summary.collision if summary is not None else None
    print(f"\n[{host} cut off {seconds:g} s at t={CUT_AT:g} s] {e.kind} {e.verdict} by {e.service}"
          f", reason {e.reason!r}: {e.detail!r}; collision: {c.detail if c else '-'!r}; states "
          f"flown {summary.states if summary else '-'}, checked {c.states_checked if c else '-'}"
          f", received {seen.states}; terminal {seen.ended_at - healed:+.1f} s from the heal; "
          f"terminal events {[(t.service.split('/')[0], t.kind, t.reason) for t in seen.terminals]}")
    # The cut was real: what crosses the host's link stopped for the cut's length (TCP resends
    # what was held back after the heal: within the lease, nothing was lost on the way).
    if host == "kinematics":
        assert seen.longest_silence("missions/state", cut, healed) >= 0.8 * seconds, seen.heard
    elif host == "collision":
        assert seen.longest_silence("gate/clearance", cut, healed) >= 0.8 * seconds, seen.heard
    else:
        assert ground_reached and not any(ground_reached)
    # One outcome: every terminal event on the bus, the API, the recording, the summary.
    outcome = (e.kind, e.verdict, e.reason)
    assert {(t.kind, t.verdict, t.reason) for t in seen.terminals} == {outcome}, seen.terminals
    assert (api["status"], api["verdict"], api["reason"]) == outcome, api
    assert (entry.status, entry.verdict, entry.reason or None) == outcome, entry
    if summary is not None:
        assert (summary.status, summary.verdict) == (e.kind, e.verdict), summary
        assert (summary.failure.reason if summary.failure else None) == e.reason
    # `safe` only with every state flown checked; anything else says why.
    if e.verdict == "safe":
        assert summary is not None and c is not None and c.states_checked == summary.states, c
    if e.kind == "failed":
        assert e.reason and e.detail, e
    if e.verdict == "unchecked":
        assert (c.detail if c else e.detail), (c, e)
    if seconds > LEASE and host == "kinematics":
        assert outcome == ("failed", "unchecked", "service-lost")
        assert "cut off from the bus" in log_of(net, "kinematics")
