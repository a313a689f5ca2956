"""A mission has one outcome: when another service ends it (the monitor that took a liveliness
lapse of the kinematics for its death, the API after a restart), the kinematics flying it stops
without an outcome of its own, and one waiting in its queue is never flown. Real processes, real
Zenoh on loopback; one slot, so the second mission waits."""

from __future__ import annotations

import pytest

from services.messages import MissionEvent, decode, mission_event
from tests.support.missions import short_paper
from tests.support.system import System
from tests.support.waits import drain, linked, next_item

pytestmark = pytest.mark.system


@pytest.fixture(scope="module")
def system():
    s = System(prefix="ended", only=("planner", "kinematics"), FLYALONG_KINEMATICS_SLOTS="1")
    s.start()
    yield s
    s.stop()


def test_a_mission_ended_elsewhere_stops_flying_and_a_queued_one_never_flies(system, paper_spec):
    slow = short_paper(paper_spec).model_copy(update={"realtime_factor": 1.0})
    with system.bus() as bus:
        keys = bus.keys
        events = {m: bus.subscribe(keys.mission(m, "events")) for m in ("flying", "waiting", "after")}
        for m in ("flying", "waiting"):
            bus.subscribe(keys.mission(m, "summary"), events[m])
        states = bus.subscribe(keys.mission("flying", "state"))
        linked(bus, ["planner", "kinematics"])
        bus.put(keys.mission("flying", "spec"), slow.model_copy(update={"id": "flying"}))
        assert next_item(states, lambda _i: True, 30, "the first mission's states")
        bus.put(keys.mission("waiting", "spec"), slow.model_copy(update={"id": "waiting"}))
        next_item(events["waiting"], lambda i: decode(MissionEvent, i.payload).kind == "queued", 30,
                  "the second mission queued behind the first")

        # As the monitor says it when it thinks the holder died; the waiting one first: ended
        # after the flight's end frees its slot, it could start before the kinematics hears.
        for m in ("waiting", "flying"):
            bus.put(keys.mission(m, "events"),
                    mission_event(m, "failed", "monitor/test", reason="service-lost",
                                  detail="kinematics service lost (test)", verdict="unchecked"))
        drain(states, quiet=1.0, limit=10.0)  # the flight stopped (it had 24 s to go)

        # The slot is free again: a third mission flies and completes; by then anything the
        # kinematics would have said of the other two has come.
        bus.put(keys.mission("after", "spec"),
                short_paper(paper_spec).model_copy(update={"id": "after",
                                                           "realtime_factor": float("inf")}))
        done = next_item(events["after"], lambda i: decode(MissionEvent, i.payload).terminal, 60,
                         "the third mission's end")
        assert decode(MissionEvent, done.payload).kind == "completed"
        heard = {m: [item for item in drain(events[m], quiet=0.5)] for m in ("flying", "waiting")}

    for m, items in heard.items():
        assert not [i for i in items if i.key.endswith("/summary")], f"{m}: a summary came"
        said = [decode(MissionEvent, i.payload) for i in items if i.key.endswith("/events")]
        from_kinematics = [e.kind for e in said if e.service.startswith("kinematics/")]
        assert not [k for k in from_kinematics if k in ("completed", "failed", "cancelled")], \
            f"{m}: the kinematics gave an outcome of its own: {from_kinematics}"
        if m == "waiting":
            assert "running" not in from_kinematics, "the ended mission was flown from the queue"
    assert "ended it failed (service-lost) while it flew here" in system.read_output()
