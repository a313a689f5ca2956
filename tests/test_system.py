"""End to end with real processes and real Zenoh sessions on loopback: `flyalong up`,
`flyalong submit`, an independent subscriber, a killed service, bad payloads."""

from __future__ import annotations

import os
import signal
import threading
import time

import pytest
import yaml

from services.bus import Liveliness
from services.client import wait_for_services
from services.messages import CancelRequest, MissionEvent, MissionSpec, RobotState, decode, load_mission
from services.registry import NAMES as SERVICES
from services.simulate import run_mission

from .conftest import PAPER, ROOT, short_paper
from .system import System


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
        time.sleep(0.2)
        r = system.run("submit", str(mission_file(tmp_path, spec)))
        assert r.returncode == 0, r.stdout + r.stderr
        assert "paper-circle completed" in r.stdout
        received = []
        while (item := inbox.get(timeout=2.0)) is not None:
            received.append(item.payload)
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
        time.sleep(0.2)
        bus.put(bus.keys.mission("garbled", "spec"), b'{"id": "garbled", "initial": 3')
        item = events.get(timeout=10)
        assert item is not None
        e = decode(MissionEvent, item.payload)
        assert e.kind == "failed" and e.reason == "invalid" and "not valid JSON" in e.detail
        bus.put(bus.keys.mission("garbled", "spec"), b'{"id": "garbled", "initial": {"joints": [1]}}')
        e = decode(MissionEvent, events.get(timeout=10).payload)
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
    watch = system.cli("watch", "--rate", "50")
    import subprocess

    proc = subprocess.Popen(watch, env=system.env, text=True, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT)
    try:
        time.sleep(1.5)
        spec = short_paper(paper_spec)
        r = system.run("submit", str(mission_file(tmp_path, spec)), "--id", "watched", "--rtf", "inf")
        assert r.returncode == 0
        time.sleep(0.5)
    finally:
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=10)
    assert proc.returncode == 0
    assert "watched accepted" in out and "watched completed" in out
    assert "watched state t=" in out and "watched summary completed" in out


def test_killed_kinematics_fails_its_mission_and_a_restarted_one_works(system, tmp_path, paper_spec):
    spec = MissionSpec.model_validate({**paper_spec.model_dump(exclude_none=True), "id": "doomed",
                                       "realtime_factor": 1.0})
    with system.bus() as bus:
        events = bus.subscribe(bus.keys.mission("doomed", "events"))
        lv = bus.watch_services(service="kinematics")
        import subprocess

        sub = subprocess.Popen(system.cli("submit", str(mission_file(tmp_path, spec))),
                               env=system.env, text=True, stdout=subprocess.PIPE,
                               stderr=subprocess.STDOUT)
        kinds = []
        deadline = time.monotonic() + 20
        while "running" not in kinds and time.monotonic() < deadline:
            item = events.get(timeout=0.5)
            if item is not None:
                kinds.append(decode(MissionEvent, item.payload).kind)
        assert "running" in kinds
        time.sleep(1.0)
        victim = system.pids()["kinematics"]
        os.kill(victim, signal.SIGKILL)
        killed_at = time.monotonic()
        failed = None
        while failed is None and time.monotonic() - killed_at < 5:
            item = events.get(timeout=0.2)
            if item is not None:
                e = decode(MissionEvent, item.payload)
                if e.kind == "failed":
                    failed = (e, time.monotonic() - killed_at)
        assert failed is not None, "nobody failed the mission"
        e, after = failed
        assert e.reason == "service-lost" and "kinematics service lost" in e.detail
        assert after < 2.0
        out, _ = sub.communicate(timeout=10)
        assert sub.returncode == 1 and "kinematics service lost" in out
        # flyalong up restarts it; wait for its new token, then a new mission completes.
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            item = lv.get(timeout=0.5)
            if isinstance(item, Liveliness) and item.alive and item.instance != f"vm-{victim}" \
                    and not item.instance.endswith(f"-{victim}"):
                break
        else:
            pytest.fail("the kinematics service was not restarted")
    r = system.run("submit", str(mission_file(tmp_path, short_paper(paper_spec))), "--id",
                   "after-restart", "--rtf", "inf")
    assert r.returncode == 0, r.stdout + r.stderr
    assert "restarted as pid" in system.read_output()


def events_of(bus, mission_id: str):
    return bus.subscribe(bus.keys.mission(mission_id, "events"))


def next_event(inbox, kinds: tuple[str, ...], timeout: float = 30.0) -> MissionEvent:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        item = inbox.get(timeout=0.2)
        if item is not None and (e := decode(MissionEvent, item.payload)).kind in kinds:
            return e
    raise AssertionError(f"no {'/'.join(kinds)} event within {timeout:g} s")


def test_a_path_as_robot_is_refused_on_the_bus(system, tmp_path, paper_spec):
    """On the bus robots and targets are model names: a path in a spec makes no service open it."""
    for field, value in (("robot", "/etc/passwd"), ("robot", "../models/chaser")):
        spec = MissionSpec.model_validate({**short_paper(paper_spec).model_dump(exclude_none=True),
                                           "id": "by-path", field: value})
        r = system.run("submit", str(mission_file(tmp_path, spec)), "--rtf", "inf")
        assert r.returncode == 2, r.stdout + r.stderr
        assert f"robot: robot {value!r}: on the bus a robot is the name of a registered model" in r.stdout
    data = short_paper(paper_spec).model_dump(exclude_none=True)
    data.update(id="target-by-path", target={**data["target"], "model": "/etc/passwd"})
    r = system.run("submit", str(mission_file(tmp_path, MissionSpec.model_validate(data))), "--rtf", "inf")
    assert r.returncode == 2 and "target.model: target '/etc/passwd': on the bus" in r.stdout, r.stdout


def test_too_close_completes_with_its_violation_the_same_as_simulate(system, tmp_path):
    spec = short_paper(load_mission(ROOT / "models" / "missions" / "too-close.yaml"))
    local = run_mission(spec).summary
    r = system.run("submit", str(mission_file(tmp_path, spec)), "--id", spec.id, "--rtf", "inf")
    assert r.returncode == 4 == run_mission(spec).exit_code, r.stdout + r.stderr
    assert f"{spec.id} completed" in r.stdout and "verdict=clearance-violated" in r.stdout
    assert "collision verdict: CLEARANCE-VIOLATED, closest " \
           f"{local.collision.min_distance * 1e3:.1f} mm" in r.stdout


def test_cancel_stops_a_flying_mission_within_half_a_second(system, tmp_path, paper_spec):
    import subprocess

    spec = MissionSpec.model_validate({**paper_spec.model_dump(exclude_none=True), "id": "to-cancel",
                                       "realtime_factor": 1.0})
    with system.bus() as bus:
        events = events_of(bus, spec.id)
        requests = bus.subscribe(bus.keys.mission(spec.id, "cancel"))
        sub = subprocess.Popen(system.cli("submit", str(mission_file(tmp_path, spec))), env=system.env,
                               text=True, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
        next_event(events, ("running",))
        time.sleep(1.0)
        r = system.run("cancel", spec.id, "--reason", "test")
        e = next_event(events, ("cancelled", "completed", "failed"), 5.0)
        request = decode(CancelRequest, requests.get(timeout=5).payload)
        out, _ = sub.communicate(timeout=20)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "to-cancel cancelled (cancelled)" in r.stdout and "cancelled by cli/" in r.stdout
    assert e.kind == "cancelled" and e.service.startswith("kinematics/") and e.detail.endswith(": test")
    # Stopped, and said so, within 0.5 s of the request (both stamped by this host's clock).
    assert e.wall_time - request.wall_time <= 0.5, e.wall_time - request.wall_time
    assert e.sim_time > 1.0
    assert sub.returncode == 5 and "CANCELLED (cancelled)" in out, out
    recording = finished(system, spec.id)
    assert recording["status"] == "cancelled"


def test_ctrl_c_on_submit_cancels_the_mission(system, tmp_path, paper_spec):
    import subprocess

    spec = MissionSpec.model_validate({**paper_spec.model_dump(exclude_none=True), "id": "ctrl-c",
                                       "realtime_factor": 1.0})
    with system.bus() as bus:
        events = events_of(bus, spec.id)
        sub = subprocess.Popen(system.cli("submit", str(mission_file(tmp_path, spec))), env=system.env,
                               text=True, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
        next_event(events, ("running",))
        sub.send_signal(signal.SIGINT)
        e = next_event(events, ("cancelled", "completed", "failed"), 5.0)
        out, _ = sub.communicate(timeout=20)
    assert e.kind == "cancelled" and "the submitter stopped following it" in e.detail
    assert sub.returncode == 5 and "CANCELLED (cancelled)" in out


def test_twenty_missions_at_once_wait_queued_and_all_complete(system, paper_spec):
    """Load is not loss: beyond the kinematics' slots missions wait `queued`, and all finish."""
    short = short_paper(paper_spec, rate_hz=200.0)
    ids = [f"crowd-{i}" for i in range(20)]
    with system.bus() as bus:
        inbox = bus.subscribe(bus.keys.all_missions("events"))
        time.sleep(0.2)
        for mid in ids:
            bus.put(bus.keys.mission(mid, "spec"),
                    short.model_copy(update={"id": mid, "realtime_factor": float("inf")}))
        ends: dict[str, MissionEvent] = {}
        queued = set()
        deadline = time.monotonic() + 120
        while len(ends) < len(ids) and time.monotonic() < deadline:
            item = inbox.get(timeout=0.5)
            if item is None:
                continue
            e = decode(MissionEvent, item.payload)
            if e.mission_id in ids:
                if e.kind == "queued":
                    queued.add(e.mission_id)
                elif e.terminal:
                    ends[e.mission_id] = e
    assert {m: e.kind for m, e in ends.items()} == {m: "completed" for m in ids}
    assert len(queued) >= 20 - 4 - 2, queued  # the ones beyond the slots waited their turn


def finished(system, mission_id: str, timeout: float = 20.0) -> dict[str, str]:
    """The outcome metadata of the recorder's finished recording of a mission."""
    from pathlib import Path

    from services.recorder.catalog import listing

    folder = Path(system.env["FLYALONG_RECORDINGS"])
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for entry in listing(folder):
            if entry.mission_id == mission_id and entry.state == "ok" and entry.status != "unfinished":
                return {"status": entry.status, "verdict": entry.verdict, "reason": entry.reason}
        time.sleep(0.2)
    raise AssertionError(f"no finished recording of {mission_id} in {folder}")


def test_paper_mission_file_is_what_make_up_submits():
    assert load_mission(PAPER).id == "paper-circle"
