"""The bus pieces: configuration, and real sessions on loopback (pub/sub, liveliness, queries).
The key space and the codec are services.messages' (tests/unit/messages/test_wire.py)."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from services.bus import Bus, BusConfig, BusConfigError, Inbox, Liveliness, load_config
from services.messages import CollisionSummary, MissionEvent, VerdictQuery, decode, encode
from tests.support.system import free_port
from tests.support.waits import until


def test_defaults_work_on_one_machine():
    c = load_config({})
    assert (c.mode, c.listen, c.connect, c.prefix) == (
        "peer", ("tcp/127.0.0.1:0",), ("tcp/127.0.0.1:7447",), "flyalong")
    seed = c.seed()
    assert seed.listen == ("tcp/127.0.0.1:7447",) and seed.connect == ()


def test_environment_overrides_the_file(tmp_path: Path):
    f = tmp_path / "bus.yaml"
    f.write_text("mode: client\nconnect: [tcp/10.0.0.1:7447]\nprefix: site-a\n")
    c = load_config({"FLYALONG_CONFIG": str(f)})
    assert (c.mode, c.connect, c.prefix, c.listen) == ("client", ("tcp/10.0.0.1:7447",), "site-a", ())
    c = load_config({"FLYALONG_CONFIG": str(f), "FLYALONG_ZENOH_CONNECT": "tcp/a:1, tcp/b:2",
                     "FLYALONG_PREFIX": "site-b"})
    assert c.connect == ("tcp/a:1", "tcp/b:2") and c.prefix == "site-b"


@pytest.mark.parametrize("env, message", [
    ({"FLYALONG_ZENOH_MODE": "mesh"}, "FLYALONG_ZENOH_MODE: expected peer, client or router"),
    ({"FLYALONG_PREFIX": "a/*"}, "FLYALONG_PREFIX: not a usable key prefix"),
    ({"FLYALONG_CONFIG": "/nonexistent.yaml"}, "FLYALONG_CONFIG=/nonexistent.yaml: cannot read"),
])
def test_bad_configuration_is_named(env, message):
    with pytest.raises(BusConfigError, match=message.replace("*", r"\*")):
        load_config(env)


def test_unknown_config_file_keys(tmp_path: Path):
    f = tmp_path / "bus.yaml"
    f.write_text("modes: peer\n")
    with pytest.raises(BusConfigError, match=r"unknown keys \['modes'\]"):
        load_config({"FLYALONG_CONFIG": str(f)})


@pytest.mark.system
def test_two_real_sessions_talk_and_see_each_other():
    port = free_port()
    seed = BusConfig(connect=(f"tcp/127.0.0.1:{port}",)).seed()
    with Bus(seed) as a, Bus(BusConfig(connect=(f"tcp/127.0.0.1:{port}",))) as b:
        lv = b.watch_services()
        inbox = b.subscribe(b.keys.all_missions("events"))
        # `a` knows b's subscriber (and so, in order, the liveliness interest declared before).
        probe = a.session.declare_publisher(a.keys.mission("m", "events"))
        until(lambda: probe.matching_status.matching, 10, "a to see b's subscriber")
        probe.undeclare()
        a.token("planner", "test-1")
        e = MissionEvent(mission_id="m", kind="accepted", service="planner/test-1", wall_time=1.0)
        a.put(a.keys.mission("m", "events"), e)
        got = inbox.get(timeout=5)
        assert got is not None and decode(MissionEvent, got.payload) == e
        seen = lv.get(timeout=5)
        assert seen == Liveliness("planner", "test-1", True)
        assert ("planner", "test-1") in b.alive()  # the same, asked rather than told


@pytest.mark.system
def test_a_query_is_answered_later_from_another_thread():
    """The verdict protocol's shape: the queryable's reader answers when it is ready; a query
    that no queryable matches returns at once with no reply."""
    import threading

    port = free_port()
    seed = BusConfig(connect=(f"tcp/127.0.0.1:{port}",)).seed()
    with Bus(seed) as a, Bus(BusConfig(connect=(f"tcp/127.0.0.1:{port}",))) as b:
        queries = Inbox()
        a.queryable(a.keys.all_missions("verdict"), queries)
        answer = CollisionSummary(verdict="unchecked", safety_clearance=0.05, detail="test")

        def reply_later() -> None:
            q = queries.get(timeout=5)
            assert q is not None
            asked = decode(VerdictQuery, q.payload.to_bytes())
            time.sleep(0.2)  # the answer comes later, from another thread: that is the point
            q.reply(str(q.key_expr), encode(answer.model_copy(update={"states_checked": asked.states})))
            q.drop()

        t = threading.Thread(target=reply_later)
        t.start()
        querier = b.session.declare_querier(b.keys.mission("m", "verdict"))
        until(lambda: querier.matching_status.matching, 10, "b to see a's queryable")
        querier.undeclare()
        got = b.ask(b.keys.mission("m", "verdict"), VerdictQuery(mission_id="m", states=7, last_seq=70), 5.0)
        t.join()
        assert [decode(CollisionSummary, p) for p in got] == [answer.model_copy(update={"states_checked": 7})]
        started = time.monotonic()
        nobody = VerdictQuery(mission_id="m", states=1, last_seq=1)
        assert b.ask("nobody/missions/m/verdict", nobody, 5.0) == []
        assert time.monotonic() - started < 2.0


@pytest.mark.system
def test_a_subscriber_that_stops_reading_holds_the_publisher_back_and_loses_nothing():
    """Every stream is BLOCK: a subscriber that reads nothing for longer than Zenoh's default
    5 s before it closes a blocked link (a recorder behind a burst) holds the publisher back;
    when it reads again, every message is there and the publisher goes on."""
    import threading

    import zenoh

    port = free_port()
    seed = BusConfig(connect=(f"tcp/127.0.0.1:{port}",)).seed()
    count, size = 2000, 10_000  # 20 MB: more than the socket buffers hold
    with Bus(seed) as a, Bus(BusConfig(connect=(f"tcp/127.0.0.1:{port}",))) as b:
        fifo = b.session.declare_subscriber(b.keys.mission("m", "state"), zenoh.handlers.FifoChannel(16))
        probe = a.session.declare_publisher(a.keys.mission("m", "state"))
        until(lambda: probe.matching_status.matching, 10, "a to see b's subscriber")
        probe.undeclare()
        sent = threading.Event()

        def publish() -> None:
            publisher = a.publisher(a.keys.mission("m", "state"))
            for i in range(count):
                publisher(i.to_bytes(4, "big") + bytes(size))
            publisher.close()
            sent.set()

        threading.Thread(target=publish, daemon=True).start()
        assert not sent.wait(6.0), "the publisher was not held back"
        got = []
        deadline = time.monotonic() + 30
        while len(got) < count and time.monotonic() < deadline:
            sample = fifo.try_recv()
            if sample is None:
                time.sleep(0.001)
                continue
            got.append(int.from_bytes(sample.payload.to_bytes()[:4], "big"))
        assert got == list(range(count))
        assert sent.wait(10.0)
        fifo.undeclare()
