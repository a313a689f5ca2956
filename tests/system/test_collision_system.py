"""The collision service end to end, with real processes and real Zenoh on loopback: `flyalong
up`, a preset submitted through the bus, and an independent subscriber that receives the
states, the clearances, the outcome and the verdict."""

from __future__ import annotations

import os

import pytest
import yaml

from services.client import wait_for_services
from services.messages import (
    Clearance,
    CollisionSummary,
    MissionEvent,
    MissionSpec,
    RobotState,
    decode,
    lines,
    load_mission,
)
from services.simulate import run_mission
from tests.support.paths import ROOT
from tests.support.system import System
from tests.support.waits import drain, linked

pytestmark = pytest.mark.system

HIT = ROOT / "models" / "missions" / "hit-carrier.yaml"


@pytest.fixture(scope="module")
def system():
    s = System(prefix="collide")
    s.start()  # `flyalong up` starts the collision service with the others
    try:
        with s.bus() as bus:
            wait_for_services(bus, ("planner", "kinematics", "collision"), timeout=20)
        yield s
    finally:
        s.stop()


def write(tmp_path, spec: MissionSpec, name: str = "m.yaml"):
    p = tmp_path / name
    p.write_text(yaml.safe_dump(spec.model_dump(mode="json", exclude_none=True)))
    return p


def test_hit_carrier_through_the_bus(system, tmp_path):
    """Through the bus the mission ends as in `flyalong simulate`: the kinematics waits for each
    state's Clearance, stops at the first state in contact, and ends it `failed: collision`
    with the collision check's first-contact time; not one state after the contact."""
    s = system
    spec = load_mission(HIT)
    mine: list[Clearance] = []
    local = run_mission(spec, observers=[lambda t, m: mine.append(m) if t == "clearance" else None]
                        ).summary
    with s.bus() as bus:
        clearances = bus.subscribe(bus.keys.mission(spec.id, "clearance"))
        states = bus.subscribe(bus.keys.mission(spec.id, "state"))
        verdicts = bus.subscribe(bus.keys.mission(spec.id, "verdict"))
        events = bus.subscribe(bus.keys.mission(spec.id, "events"))
        linked(bus, ["collision", "planner", "kinematics"])
        # A garbled state to check first: the service must shrug it off and go on.
        bus.put(bus.keys.gate(spec.id, "state"), b'{"mission_id": "hit-carrier", "seq": "x"')
        r = s.run("submit", str(write(tmp_path, spec)), "--rtf", "inf")
        verdict_item = verdicts.get(timeout=20)
        # blocks of the stream, a message a line
        received = [decode(Clearance, m) for i in drain(clearances) for m in lines(i.payload)]
        flown = [decode(RobotState, m) for i in drain(states, 0.2) for m in lines(i.payload)]
        seen_events = [decode(MissionEvent, i.payload) for i in drain(events, 0.2)]
    # The submitter is told the mission is not flyable, with the same lines as simulate ...
    assert r.returncode == 1, r.stdout + r.stderr
    assert "FAILED (collision) at t=8.401 s: end_detector touches carrier/bus at t=8.401 s" in r.stdout
    assert "collision verdict: COLLISION" in r.stdout
    # ... an independent subscriber got one Clearance per state, in order, the very ones
    # `flyalong simulate` computes (same floats: the states are the same), and the states
    # stop at the first one in contact ...
    assert len(received) == len(flown) == local.collision.states_checked == local.states == 842
    assert received == mine
    assert [c.in_collision for c in received].index(True) == len(received) - 1
    assert flown[-1].t == received[-1].t == local.duration
    # ... the outcome once, from the kinematics: failed, collision, at first contact ...
    terminal = [e for e in seen_events if e.terminal]
    assert len(terminal) == 1 and terminal[0].service.startswith("kinematics/")
    assert (terminal[0].kind, terminal[0].reason, terminal[0].verdict) == ("failed", "collision", "collision")
    assert terminal[0].sim_time == local.collision.first_time == local.failure.time
    # ... and the verdict: the same numbers as `flyalong simulate` computes.
    assert verdict_item is not None
    assert decode(CollisionSummary, verdict_item.payload) == local.collision
    log = s.read_output()  # the services' stderr goes to `flyalong up`'s
    assert "collide/gate/hit-carrier/state: ignored (1 so far): not valid JSON" in log


def test_a_target_that_does_not_load_fails_the_mission_by_name(system, tmp_path):
    s = system
    data = load_mission(HIT).model_dump(exclude_none=True)
    data.update(id="no-target-here", target={"model": "hubble", "pose": {"position": [2, 0, 0]}})
    r = s.run("submit", str(write(tmp_path, MissionSpec.model_validate(data))), "--rtf", "inf")
    assert r.returncode == 2  # a bad field of the mission, as `flyalong simulate` says it
    assert "failed (invalid)" in r.stdout and "target.model: unknown target 'hubble'" in r.stdout


def test_the_service_is_still_up_after_all_that(system):
    pid = system.pids()["collision"]
    assert "collision (pid" not in system.read_output()  # never exited (and restarted)
    os.kill(pid, 0)  # raises if it is gone
    with system.bus() as bus:
        seen = wait_for_services(bus, ("collision",), timeout=10)
    assert [i.rsplit("-", 1)[1] for i in seen["collision"]] == [str(pid)]
