"""services.bus.service: what every service shares, on real Zenoh sessions on loopback: what it
listens to reaches its handlers by topic (an event decoded), a query reaches its answer, a
handler's bug is logged and the loop goes on, a late joiner asks once, and its log lines carry
the service, the instance and the mission."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator

import pytest

from services.bus import Bus, BusConfig, Received
from services.bus.service import Service
from services.messages import MissionEvent, encode, mission_event
from tests.support.system import free_port
from tests.support.waits import until

pytestmark = pytest.mark.system


class Echo(Service):
    name = "echo"

    def __init__(self, bus: Bus, stop: threading.Event) -> None:
        super().__init__(bus, stop, instance="test-1")
        self.heard: list[tuple[str, str, object]] = []
        self.ticks = 0
        self.listen("spec", lambda mid, payload: self.heard.append(("spec", mid, payload)))
        self.listen("events", lambda mid, e: self.heard.append(("events", mid, e)))
        self.listen("state", self.on_gate_state, space="gate")
        self.answer("plan", self.on_query)

    def on_gate_state(self, mid: str, payload: bytes) -> None:
        if payload == b"bug":
            raise RuntimeError("a handler's bug")
        self.heard.append(("gate-state", mid, payload))

    def on_query(self, query) -> None:
        query.reply(str(query.key_expr), b"the plan of " + str(query.key_expr).encode())
        query.drop()

    def tick(self, now: float) -> None:
        self.ticks += 1


@pytest.fixture
def buses() -> Iterator[tuple[Bus, Bus]]:
    port = free_port()
    seed = BusConfig(connect=(f"tcp/127.0.0.1:{port}",)).seed()
    with Bus(seed) as a, Bus(BusConfig(connect=(f"tcp/127.0.0.1:{port}",))) as b:
        yield a, b


@pytest.fixture
def echo(buses) -> Iterator[tuple[Echo, Bus]]:
    a, b = buses
    stop = threading.Event()
    service = Echo(a, stop)
    thread = threading.Thread(target=service.run, daemon=True)
    thread.start()
    probe = b.session.declare_publisher(b.keys.mission("m-1", "spec"))
    until(lambda: probe.matching_status.matching, 10, "b to see the service's subscriber")
    probe.undeclare()
    yield service, b
    stop.set()
    thread.join(timeout=5)


def test_messages_reach_their_topics_handler_and_an_event_comes_decoded(echo):
    service, b = echo
    b.put(b.keys.mission("m-1", "spec"), b"{}")
    e = mission_event("m-1", "accepted", "planner/x")
    b.put(b.keys.mission("m-1", "events"), e)
    b.put(b.keys.mission("m-1", "events"), b"not an event")  # dropped, not a crash
    b.put(b.keys.gate("m-1", "state"), b"bug")  # the handler raises: logged, the loop goes on
    b.put(b.keys.gate("m-1", "state"), b"block")
    b.put(b.keys.mission("m-1", "summary"), b"{}")  # nobody listens to it here
    until(lambda: len(service.heard) >= 3, 10, "the three messages")
    time.sleep(0.2)  # and nothing more: the bad event and the summary are not handed on
    heard = {kind: (mid, message) for kind, mid, message in service.heard}  # keys are not ordered
    assert len(service.heard) == 3 and heard["spec"] == ("m-1", b"{}")
    assert isinstance(heard["events"][1], MissionEvent) and heard["events"] == ("m-1", e)
    assert heard["gate-state"] == ("m-1", b"block")
    assert service.ticks > 0


def test_a_query_reaches_its_answer(echo):
    service, b = echo
    key = b.keys.mission("m-2", "plan")
    until(lambda: b.fetch(key, 2.0) is not None, 10, "the answer")
    assert b.fetch(key, 2.0) == b"the plan of " + key.encode()


def test_a_late_joiner_asks_once_a_mission(buses):
    a, b = buses
    service = Echo(a, threading.Event())
    asked: list[str] = []
    queries = b.session.declare_queryable(b.keys.all_missions("spec"),
                                          lambda q: (asked.append(str(q.key_expr)),
                                                     q.reply(str(q.key_expr), encode(
                                                         mission_event("m-3", "accepted", "x")))))
    try:
        assert service.ask_start("m-3") and not service.ask_start("m-3")
        until(lambda: asked, 10, "the planner to be asked")
        # The answer comes in as a published message does (beside the service's own queryable's
        # query for the plan, which it also asked for).
        items = [service.inbox.get(timeout=5) for _ in range(2)]
        replies = [i for i in items if isinstance(i, Received)]
        assert [r.key for r in replies] == [a.keys.mission("m-3", "spec")]
    finally:
        queries.undeclare()


def test_a_services_log_line_names_it_its_instance_and_the_mission(buses, capsys):
    a, _ = buses
    service = Echo(a, threading.Event())
    service.log("checking", "m-4")
    service.log("up")
    assert capsys.readouterr().err.splitlines()[-2:] == ["[echo/test-1] m-4: checking",
                                                         "[echo/test-1] up"]
