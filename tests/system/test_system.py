"""End to end with real processes and real Zenoh sessions on loopback: `flyalong up`,
`flyalong submit`, an independent subscriber, a killed service, bad payloads."""

from __future__ import annotations

import itertools
import json
import os
import signal
import threading
import time

import pytest
import yaml

from services.bus import Liveliness
from services.client import wait_for_services
from services.messages import MissionEvent, MissionSpec, RobotState, decode, lines
from services.registry import NAMES as SERVICES
from services.simulate import run_mission
from tests.support.missions import short_paper
from tests.support.paths import PAPER
from tests.support.system import System, one_per_message
from tests.support.waits import drain, linked, next_item

pytestmark = pytest.mark.system


@pytest.fixture(scope="module")
def system():
    s = System()
    s.start()
    yield s
    s.stop()


def mission_file(tmp_path, spec: MissionSpec, name: str = "m.yaml"):
    p = tmp_path / name
    p.write_text(yaml.safe_dump(spec.model_dump(mode="json", exclude_none=True)))
    return p


def test_up_prints_what_runs_where(system):
    out = system.read_output()
    assert f"Flyalong is up; bus: {system.endpoint}" in out
    assert set(system.pids()) == set(SERVICES)
    with system.bus() as bus:
        seen = wait_for_services(bus, SERVICES, timeout=10)
    assert {n: len(seen[n]) for n in SERVICES} == {n: 1 for n in SERVICES}


def test_distributed_stream_equals_simulate_sample_for_sample(system, tmp_path, paper_spec):
    """The paper mission through the bus (real-time factor inf): an independent subscriber
    gets exactly the states `flyalong simulate` computes, the same floats."""
    spec = MissionSpec.model_validate({**paper_spec.model_dump(exclude_none=True),
                                       "realtime_factor": float("inf")})
    local: list[RobotState] = []
    run_mission(spec, [local.append])
    with system.bus() as bus:
        inbox = bus.subscribe(bus.keys.mission(spec.id, "state"))
        linked(bus, ["kinematics"])
        r = system.run("submit", str(mission_file(tmp_path, spec)))
        assert r.returncode == 0, r.stdout + r.stderr
        assert "paper-circle completed" in r.stdout
        received = [item.payload for item in one_per_message(drain(inbox, quiet=2.0))]
    assert len(received) == len(local) == 8501
    for payload, state in zip(received, local, strict=True):
        assert payload == state.model_dump_json().encode()


def test_two_missions_at_once(system, tmp_path, paper_spec):
    short = short_paper(paper_spec)
    files = [mission_file(tmp_path, short, f"{i}.yaml") for i in range(2)]
    results = {}

    def go(i: int) -> None:
        results[i] = system.run("submit", str(files[i]), "--id", f"twin-{i}", "--rtf", "inf")

    threads = [threading.Thread(target=go, args=(i,)) for i in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for i in range(2):
        assert results[i].returncode == 0, results[i].stdout + results[i].stderr
        assert f"twin-{i} completed" in results[i].stdout


def test_malformed_spec_is_a_failed_event_and_the_planner_goes_on(system, tmp_path, paper_spec):
    with system.bus() as bus:
        events = bus.subscribe(bus.keys.mission("garbled", "events"))
        linked(bus, ["planner"])
        bus.put(bus.keys.mission("garbled", "spec"), b'{"id": "garbled", "initial": 3')
        def outcome():  # the services' claims of the mission (`claimed`) come on the way
            item = next_item(events, lambda i: decode(MissionEvent, i.payload).kind != "claimed",
                             10, "the planner's answer")
            return decode(MissionEvent, item.payload)

        e = outcome()
        assert e.kind == "failed" and e.reason == "invalid" and "not valid JSON" in e.detail
        bus.put(bus.keys.mission("garbled", "spec"), b'{"id": "garbled", "initial": {"joints": [1]}}')
        e = outcome()
        assert e.kind == "failed" and e.detail.endswith("trajectory: Field required")
    r = system.run("submit", str(mission_file(tmp_path, short_paper(paper_spec))), "--rtf", "inf")
    assert r.returncode == 0, r.stdout + r.stderr


def test_submit_of_a_bad_file_names_the_field(system, tmp_path):
    data = yaml.safe_load(PAPER.read_text())
    data["trajectory"][1]["radius"] = 0
    p = tmp_path / "bad.yaml"
    p.write_text(yaml.safe_dump(data))
    r = system.run("submit", str(p))
    assert r.returncode == 2
    assert "trajectory[1].circle.radius: Input should be greater than 0" in r.stderr


def test_unreachable_mission_fails_through_the_bus(system, tmp_path, paper_spec):
    data = paper_spec.model_dump(exclude_none=True)
    data["trajectory"][1]["frame"]["position"] = [4.0, 0.0, 0.0]
    r = system.run("submit", str(mission_file(tmp_path, MissionSpec.model_validate(data))))
    assert r.returncode == 1
    assert "failed (unreachable)" in r.stdout


def test_watch_prints_the_stream(system, tmp_path, paper_spec):
    with system.launch("watch", "--rate", "50") as watch:
        watch.out.wait_for("watching ", 30)  # subscribed (the submit's start-up outlasts gossip)
        spec = short_paper(paper_spec)
        r = system.run("submit", str(mission_file(tmp_path, spec)), "--id", "watched", "--rtf", "inf")
        assert r.returncode == 0
        watch.out.wait_for("watched summary completed", 20)
    out = watch.stop()
    assert watch.proc.returncode == 0, out
    assert "watched accepted" in out and "watched completed" in out
    assert "watched state t=" in out and "watched summary completed" in out
    # Thinned to --rate a second: of a kept block (up to 64 states) only its newest is shown.
    shown = [float(line.split("t=")[1].split()[0]) for line in out.splitlines()
             if line.startswith("watched state t=")]
    gaps = [b - a for a, b in itertools.pairwise(shown)]
    assert shown == sorted(shown) and all(g > 1.5 / spec.state_rate_hz for g in gaps), shown


def test_killed_kinematics_fails_its_mission_and_a_restarted_one_works(system, tmp_path, paper_spec):
    spec = MissionSpec.model_validate({**paper_spec.model_dump(exclude_none=True), "id": "doomed",
                                       "realtime_factor": 1.0})
    with system.bus() as bus:
        events = bus.subscribe(bus.keys.mission("doomed", "events"))
        states = bus.subscribe(bus.keys.mission("doomed", "state"))
        lv = bus.watch_services(service="kinematics")
        linked(bus, ["planner", "kinematics", "monitor"])
        with system.launch("submit", str(mission_file(tmp_path, spec))) as sub:
            next_item(events, lambda i: decode(MissionEvent, i.payload).kind == "running", 20,
                      "the mission to run")
            # Mid-flight: a second into the mission (real time), states coming.
            next_item(states, lambda i: json.loads(lines(i.payload)[-1])["t"] >= 1.0, 20,
                      "a state at t >= 1 s")
            victim = system.pids()["kinematics"]
            os.kill(victim, signal.SIGKILL)
            killed_at = time.monotonic()
            item = next_item(events, lambda i: decode(MissionEvent, i.payload).kind == "failed", 5,
                             "somebody to fail the mission")
            after = time.monotonic() - killed_at
            e = decode(MissionEvent, item.payload)
            assert e.reason == "service-lost" and "kinematics service lost" in e.detail
            assert after < 2.0
            out = sub.wait(timeout=10)
            assert sub.proc.returncode == 1 and "kinematics service lost" in out
        # flyalong up restarts it; wait for its new token, then a new mission completes.
        next_item(lv, lambda i: isinstance(i, Liveliness) and i.alive
                  and not i.instance.endswith(f"-{victim}"), 30, "the kinematics service restarted")
    r = system.run("submit", str(mission_file(tmp_path, short_paper(paper_spec))), "--id",
                   "after-restart", "--rtf", "inf")
    assert r.returncode == 0, r.stdout + r.stderr
    assert "restarted as pid" in system.read_output()
