"""The bus pieces: configuration, key space, codec, and a real session pair on loopback."""

from __future__ import annotations

from pathlib import Path

import pytest

from services.bus import (
    Bus,
    BusConfig,
    BusConfigError,
    DecodeError,
    Keys,
    Liveliness,
    decode,
    encode,
    load_config,
)
from services.messages import MissionEvent

from .system import free_port
from .waits import until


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


def test_key_space():
    k = Keys("flyalong")
    assert k.mission("paper-circle", "state") == "flyalong/missions/paper-circle/state"
    assert k.all_missions("spec") == "flyalong/missions/*/spec"
    assert k.all_missions("**") == "flyalong/missions/**"
    assert k.service("kinematics", "host-12") == "flyalong/services/kinematics/host-12"
    assert k.parse_mission("flyalong/missions/m-1/events") == ("m-1", "events")
    assert k.parse_mission("flyalong/missions/m-1/nope") is None
    assert k.parse_mission("other/missions/m-1/events") is None
    assert Keys("site/a").parse_mission("site/a/missions/x/plan") == ("x", "plan")
    assert k.parse_service("flyalong/services/planner/h-1") == ("planner", "h-1")
    with pytest.raises(ValueError, match="unknown topic"):
        k.mission("m", "telemetry")


def test_codec_round_trip_and_errors():
    e = MissionEvent(mission_id="m", kind="failed", service="s/1", wall_time=1.5, reason="io")
    assert decode(MissionEvent, encode(e)) == e
    with pytest.raises(DecodeError, match="not a valid MissionEvent: kind: Input should be"):
        decode(MissionEvent, encode(e).replace(b'"failed"', b'"exploded"'))
    with pytest.raises(DecodeError, match="Invalid JSON"):
        decode(MissionEvent, b"{")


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
