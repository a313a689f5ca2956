"""The SSE fan-out (services/api/sse.py): one database read per wake-up of a mission however
many follow it, each stored event to each stream once, and the live states thinned per client
to the rate it asked for, never above it."""

from __future__ import annotations

import asyncio
import time

import pytest

from services.api import sse
from services.api.live import EventHub, LatestStates
from services.api.store import Store
from services.messages import MissionEvent, MissionSpec, load_mission
from tests.support.paths import PAPER

CLIENTS = 20
SECONDS = 3.0


@pytest.fixture
def store(tmp_path):
    s = Store(f"sqlite:///{tmp_path / 'api.db'}")
    base = load_mission(PAPER).model_dump(exclude_none=True)
    s.admit(MissionSpec.model_validate({**base, "id": "fan"}), "h", None, 10)
    yield s
    s.close()


def ev(kind: str, detail: str = "") -> MissionEvent:
    return MissionEvent(mission_id="fan", kind=kind, service="kinematics/a", wall_time=time.time(),
                        detail=detail)


async def follow(store: Store, hub: EventHub, states: LatestStates, hz: float,
                 frames: list[bytes]) -> None:
    async for chunk in sse.stream(store, hub, states, "fan", 0, hz):
        frames.append(chunk)


def test_many_followers_one_read_per_event_and_each_gets_the_rate_it_asked(store, monkeypatch):
    reads = 0
    real = store.follow

    def counted(*args):
        nonlocal reads
        reads += 1
        return real(*args)

    monkeypatch.setattr(store, "follow", counted)
    hub, states = EventHub(), LatestStates()
    payload = ev("running").model_dump_json().encode()  # any one-line JSON stands for a state
    store.record_event(ev("running"))
    got: list[list[bytes]] = [[] for _ in range(CLIENTS + 1)]

    async def main() -> None:
        hub.bind(asyncio.get_running_loop())
        tasks = [asyncio.create_task(follow(store, hub, states, 10.0, got[k])) for k in range(CLIENTS)]
        tasks.append(asyncio.create_task(follow(store, hub, states, 2.0, got[CLIENTS])))

        async def publish() -> None:  # states at 100 Hz
            while True:
                states.offer("fan", payload)
                await asyncio.sleep(0.01)

        pub = asyncio.create_task(publish())
        await asyncio.sleep(0.5)
        before = reads
        for i in range(5):
            store.record_event(ev("running", f"event {i}"))
            hub.notify("fan")
            await asyncio.sleep(SECONDS / 5)
        during = reads - before
        pub.cancel()
        for t in tasks:
            t.cancel()
        await asyncio.gather(*tasks, pub, return_exceptions=True)
        assert during <= 5 + SECONDS / sse.POLL + 1  # per wake-up and poll, not per client
        assert not hub.channels and not hub.waiting  # the channel went with its last stream

    asyncio.run(main())
    for frames in got:
        events = [f for f in frames if f.startswith(b"id: ")]
        assert [f.split(b"\n", 1)[0] for f in events] == [f"id: {n}".encode() for n in range(1, 7)]
    # The live states, each stream on its own grid: what it asked for, never more.
    span = SECONDS + 0.5
    for frames in got[:CLIENTS]:
        n = sum(f.startswith(b"event: state") for f in frames)
        assert 0.8 * 10 * span <= n <= 10 * span + 1
    slow = sum(f.startswith(b"event: state") for f in got[CLIENTS])
    assert 0.8 * 2 * span <= slow <= 2 * span + 1


def test_a_stream_ends_after_the_terminal_event_and_the_channel_with_it(store):
    hub, states = EventHub(), LatestStates()
    for kind in ("accepted", "running", "completed"):
        store.record_event(ev(kind))

    async def main() -> list[bytes]:
        hub.bind(asyncio.get_running_loop())
        frames: list[bytes] = []
        await asyncio.wait_for(follow(store, hub, states, 0.0, frames), 10)
        assert not hub.channels
        return frames

    frames = asyncio.run(main())
    assert [f.split(b"\n", 1)[0] for f in frames if f.startswith(b"id: ")] == [b"id: 1", b"id: 2", b"id: 3"]
