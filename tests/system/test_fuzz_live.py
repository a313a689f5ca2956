"""A running system fuzzed on every key: garbage of every kind published on every mission topic
(and the verdict query key), then every service must still be the same instance (nothing
crashed and was restarted) and a valid mission must complete. The per-path properties are
tests/unit/messages/test_decode_paths.py."""

from __future__ import annotations

import json
import random
import time

import pytest

from services.client import wait_for_services
from services.messages import TOPICS, MissionEvent, VerdictQuery, decode, encode
from services.registry import NAMES as SERVICES
from tests.support.missions import short_paper
from tests.support.system import System

pytestmark = pytest.mark.system


def garbage(rng: random.Random, mission_id: str) -> list[bytes]:
    deep = b"[" * 50_000 + b"]" * 50_000
    shaped = [{"mission_id": mission_id, "id": mission_id, "seq": "x", "t": float("nan"),
               "kind": "completed", "verdict": "safe"},
              {"mission_id": mission_id, "q": [1.0] * 100_000},
              {"mission_id": mission_id, "kind": "failed", "service": "x" * 100_000, "wall_time": 1e308},
              {"id": mission_id, "initial": {"joints": [1e308] * 6}, "trajectory": [{"type": "circle"}]},
              {"id": mission_id, "robot": "/etc/passwd", "initial": {"joints": [0] * 6},
               "trajectory": [{"type": "hold", "duration": 1}]}]
    out = [deep, b'{"a":' * 30_000 + b"1" + b"}" * 30_000, b"", b"\xff\xfe\x00", b"null", b"[]",
           b"Infinity"]
    out += [json.dumps(s).encode() for s in shaped]
    out += [rng.randbytes(rng.randint(1, 400)) for _ in range(20)]
    return out


def test_no_payload_on_any_key_takes_a_service_down(tmp_path, paper_spec):
    rng = random.Random(20261216)
    system = System(prefix="fuzzed")
    system.start()
    try:
        with system.bus() as bus:
            before = {s: sorted(i) for s, i in wait_for_services(bus, SERVICES, timeout=30).items()}
            for mission_id in ("fuzz-a", "fuzz-b"):
                for topic in TOPICS:
                    for payload in garbage(rng, mission_id):
                        bus.put(bus.keys.mission(mission_id, topic), payload)
                bad_query = VerdictQuery(mission_id="other", states=10**9, last_seq=-1)
                bus.ask(bus.keys.mission(mission_id, "verdict"), bad_query, 3.0)
            time.sleep(2.0)  # let every service chew on it
            # A valid mission after all that: flown and completed by the same instances.
            spec = short_paper(paper_spec).model_copy(update={"id": "after-fuzz",
                                                               "realtime_factor": float("inf")})
            events = bus.subscribe(bus.keys.mission(spec.id, "events"))
            time.sleep(0.2)
            bus.put(bus.keys.mission(spec.id, "spec"), encode(spec))
            end = None
            deadline = time.monotonic() + 90
            while end is None and time.monotonic() < deadline:
                item = events.get(timeout=0.5)
                if item is not None and (e := decode(MissionEvent, item.payload)).terminal:
                    end = e
            assert end is not None and (end.kind, end.verdict) == ("completed", "safe"), end
            after = {s: sorted(i) for s, i in wait_for_services(bus, SERVICES, timeout=10).items()}
        assert after == before, "a service was restarted"
        assert "exited with code" not in system.read_output()
    finally:
        system.stop()
