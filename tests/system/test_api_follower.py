"""The API's follower (services.api.follower) on a real Zenoh session and a real SQLite store:
a spec is sent again while the planner has not answered it, and never while the mission's
answers are still waiting in the follower's inbox (a lagging follower once sent a finished
mission's spec again, and the mission was flown twice)."""

from __future__ import annotations

import time

import pytest

from services.api.follower import RESEND, Follower
from services.api.live import EventHub, LatestStates
from services.api.store import Store
from services.bus import Bus, BusConfig, Liveliness, Received
from services.messages import MissionSpec, encode, load_mission, mission_event
from tests.support.paths import PAPER
from tests.support.system import free_port
from tests.support.waits import drain, linked

pytestmark = pytest.mark.system  # real Zenoh sessions on loopback


def spec(mission_id: str) -> MissionSpec:
    return load_mission(PAPER).model_copy(update={"id": mission_id})


@pytest.fixture
def follower(tmp_path):
    port = free_port()
    with Bus(BusConfig(connect=(f"tcp/127.0.0.1:{port}",)).seed()) as bus, \
            Bus(BusConfig(connect=(f"tcp/127.0.0.1:{port}",))) as planner:
        bus.token("api", "test")
        store = Store(f"sqlite:///{tmp_path / 'api.db'}")
        f = Follower(bus, store, LatestStates(), EventHub(), tmp_path, "api/test")
        f.handle(Liveliness("planner", "p", True))
        specs = planner.subscribe(planner.keys.all_missions("spec"))
        linked(planner, ["api"])
        yield f, store, specs
        f.close()
        store.close()


def submitted(f: Follower, store: Store, mission_id: str) -> None:
    """Admitted and published as POST /missions does, long enough ago to be due again."""
    s = spec(mission_id)
    store.admit(s, mission_id, None, 100)
    f.publish_spec(s, mission_id)
    f._sent[mission_id] -= RESEND


def heard(f: Follower, mission_id: str, *kinds: str) -> None:
    for kind in kinds:
        e = mission_event(mission_id, kind, "kinematics/k" if kind == "completed" else "planner/p",
                          verdict="safe" if kind == "completed" else None)
        f.inbox.put(Received(f.bus.keys.mission(mission_id, "events"), encode(e)))


def read_all(f: Follower) -> None:
    """What the follower's thread does between two ticks: read everything heard."""
    time.sleep(0.2)  # its own spec comes back through its subscription
    while (item := f.inbox.get(timeout=0)) is not None:
        f.handle(item)


def sent(specs) -> list[str]:
    return [item.key.rsplit("/", 2)[-2] for item in drain(specs, quiet=0.5)]


def test_a_spec_nobody_answered_is_sent_again(follower):
    f, store, specs = follower
    submitted(f, store, "unanswered")
    assert sent(specs) == ["unanswered"]
    read_all(f)
    f.tick()
    assert sent(specs) == ["unanswered"]
    assert f.counters.specs_sent == 2


def test_no_spec_is_sent_again_while_its_answers_wait_to_be_read(follower):
    f, store, specs = follower
    submitted(f, store, "flown")
    heard(f, "flown", "accepted", "planned", "running", "completed")
    assert sent(specs) == ["flown"]
    f.tick()  # the inbox holds the mission's whole life: nothing is due yet
    read_all(f)
    f.release_held("flown")
    assert store.get("flown").status == "completed"
    f.tick()
    time.sleep(0.2)
    assert sent(specs) == []
    assert f.counters.specs_sent == 1
