"""Back-pressure, end to end: `flyalong up` (API, planner, kinematics, collision, monitor), real
processes, real Zenoh on loopback. A collision service stalled mid-mission (SIGSTOP: alive, its
liveliness token up, doing nothing) holds the flight back instead of letting it fly unchecked,
and the API says meanwhile that the mission waits for its check; one that is gone (killed, then
restarted by `flyalong up`) holds a new mission back before it flies. Both end with the verdict
the in-process run gives, over every state flown."""

from __future__ import annotations

import functools
import os
import signal
import time

import pytest

from services.client import wait_for_services
from services.messages import MissionSpec, load_mission
from services.simulate import run_mission
from tests.support import waits
from tests.support.missions import short_paper
from tests.support.paths import PAPER
from tests.support.system import System
from tests.support.waits import drain

pytestmark = pytest.mark.system

TERMINAL = ("completed", "failed", "cancelled")
STALL = 6.0  # s the collision service is stopped: well past the old 3 s step wait, within the
# bus's lease (10 s), so its token stays up: "alive but stalled"
until = functools.partial(waits.until, timeout=90.0, what="condition", poll=0.1)


@pytest.fixture(scope="module")
def system():
    s = System(prefix="stall", only=("api", "planner", "kinematics", "collision", "monitor"))
    s.start(timeout=120)
    yield s
    s.stop()



def spec(rtf: float) -> MissionSpec:
    return short_paper(load_mission(PAPER)).model_copy(update={"realtime_factor": rtf})


def body(s: MissionSpec, description: str) -> dict:
    doc = s.model_dump(mode="json", exclude_none=True)
    doc["realtime_factor"] = "Infinity" if doc["realtime_factor"] == float("inf") else doc["realtime_factor"]
    del doc["id"]
    return doc | {"description": description}


def watch(http, mid: str, seen: set[str]) -> dict:
    """The mission as the API has it, its activity noted."""
    m = http.get(f"/missions/{mid}").json()
    if m["activity"]:
        seen.add(m["activity"])
    return m


def checked_in_full(m: dict, local) -> None:
    """A real verdict: the in-process one, over every state flown."""
    assert m["status"] == "completed" and m["verdict"] == local.verdict == "safe", m
    states = m["summary"]["states"]
    assert m["summary"]["collision"]["states_checked"] == states == local.states, m["summary"]
    assert m["activity"] is None  # ended: doing nothing


def test_a_stalled_collision_service_holds_the_flight_back_and_the_verdict_is_real(system, http):
    s = spec(2.0)  # 24.5 s of mission in ~12 s
    local = run_mission(s).summary
    mid = http.post("/missions", json=body(s, "stalled check")).json()["id"]
    seen: set[str] = set()
    with system.bus() as bus:
        states = bus.subscribe(bus.keys.mission(mid, "state"))
        until(lambda: len(drain(states, quiet=0.0)) > 0, what="the mission flying")
        collision = system.pids()["collision"]
        os.kill(collision, signal.SIGSTOP)
        try:
            stopped = time.monotonic()
            until(lambda: watch(http, mid, seen)["activity"] == "waiting-for-check", timeout=STALL,
                  what="the API saying the mission waits for its check")
            time.sleep(max(0.0, stopped + 1.0 - time.monotonic()))
            drain(states, quiet=0.0)  # a block cleared just before the stop may still come
            while time.monotonic() - stopped < STALL:
                m = watch(http, mid, seen)
                assert m["status"] == "running", m  # held, not flown on unchecked
                time.sleep(0.2)
            assert drain(states, quiet=0.0) == []  # nothing was published while it was stalled
        finally:
            os.kill(collision, signal.SIGCONT)
    m = until(lambda: (m := watch(http, mid, seen))["status"] in TERMINAL and m, what="its end")
    checked_in_full(m, local)
    told = [r["event"] for r in m["events"] if r["event"].get("activity")]
    assert [e["activity"] for e in told][:1] == ["flying"] and "waiting-for-check" in seen
    wait = next(e for e in told if e["activity"] == "waiting-for-check")
    assert "waiting for the collision check" in wait["detail"] and wait["kind"] == "running"
    after = told[told.index(wait) + 1:]
    assert after and after[0]["activity"] == "flying"  # and on again once it went on
    assert system.pids()["collision"] == collision  # the same process: stalled, not restarted


def test_with_the_collision_service_gone_a_mission_waits_to_fly_and_flies_checked(system, http):
    s = spec(float("inf"))
    local = run_mission(s).summary
    old = system.pids()["collision"]
    os.kill(old, signal.SIGKILL)  # `flyalong up` starts it again (it had run for more than 10 s)
    mid = http.post("/missions", json=body(s, "no checker yet")).json()["id"]
    seen: set[str] = set()
    m = until(lambda: (m := watch(http, mid, seen))["activity"] == "waiting-for-checker" and m,
              timeout=30, what="the API saying the mission waits for a collision service")
    assert m["status"] in ("accepted", "planned", "queued") and m["events"][-1]["event"]["kind"] == "queued"
    m = until(lambda: (m := watch(http, mid, seen))["status"] in TERMINAL and m, what="its end")
    checked_in_full(m, local)
    with system.bus() as bus:
        alive = wait_for_services(bus, ("collision",), timeout=20)["collision"]
    now = [int(i.rsplit("-", 1)[1]) for i in alive]
    assert now and old not in now  # flown with the new one
    queued = [r["event"] for r in m["events"] if r["event"]["kind"] == "queued"]
    assert "waiting for a collision service" in queued[0]["detail"]
