"""The fault matrix (docs/reliability.md): kill -9 of each service in the middle of a mission,
with real processes on loopback. Each row: what the mission ends as, and what the restarted
service does. (The kinematics' row is tests/system/test_system.py's killed-kinematics test.)"""

from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path

import pytest
import yaml

from services.messages import MissionEvent, MissionSpec, MissionSummary, decode
from services.recorder.catalog import listing
from tests.support.missions import short_paper
from tests.support.system import System, one_per_message
from tests.support.waits import until

pytestmark = pytest.mark.system


@pytest.fixture(scope="module")
def system():
    s = System(prefix="faults")
    s.start()
    yield s
    s.stop()


def current_pid(bus, service: str) -> int:
    """The pid of the live instance of `service` (instance names are host-pid)."""
    def live() -> int | None:
        alive = [i for s, i in bus.alive(service) if s == service]
        return int(alive[0].rsplit("-", 1)[1]) if alive else None

    return until(live, 30, f"a live {service} instance", poll=0.2)


def fly_and_kill(system: System, tmp_path: Path, paper_spec, mission_id: str, victim: str,
                 after_states: int = 200) -> tuple[MissionEvent, MissionSummary | None, str, int]:
    """Submit a short mission at 3x wall clock, kill -9 `victim` once `after_states` states
    have gone out, follow the mission to its end. (terminal event, summary, submit's output,
    the killed pid)."""
    spec = MissionSpec.model_validate({**short_paper(paper_spec).model_dump(exclude_none=True),
                                       "id": mission_id, "realtime_factor": 3.0})
    f = tmp_path / f"{mission_id}.yaml"
    f.write_text(yaml.safe_dump(spec.model_dump(mode="json", exclude_none=True)))
    with system.bus() as bus:
        pid = current_pid(bus, victim)
        events = bus.subscribe(bus.keys.mission(mission_id, "events"))
        bus.subscribe(bus.keys.mission(mission_id, "summary"), events)
        states = bus.subscribe(bus.keys.mission(mission_id, "state"))
        sub = subprocess.Popen(system.cli("submit", str(f)), env=system.env, text=True,
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
        seen = 0

        def flown() -> bool:
            nonlocal seen
            if (item := states.get(timeout=0.5)) is not None:
                seen += len(one_per_message([item]))
            return seen >= after_states

        until(flown, 60, f"{after_states} states of {mission_id} (the mission flying)", poll=0)
        os.kill(pid, signal.SIGKILL)
        terminal: MissionEvent | None = None
        summary: MissionSummary | None = None

        def listen() -> None:  # to the next item on the mission's events and summary keys
            nonlocal terminal, summary
            item = events.get(timeout=0.5)
            if item is None:
                return
            if item.key.endswith("/summary"):
                summary = decode(MissionSummary, item.payload)
            elif (e := decode(MissionEvent, item.payload)).terminal and terminal is None:
                terminal = e

        def ended() -> bool:
            if terminal is None:
                listen()
            return terminal is not None

        def summed_up() -> bool:
            if summary is None:
                listen()
            return summary is not None

        started = time.monotonic()
        try:
            until(ended, 60, f"the terminal event of {mission_id}", poll=0)
        except AssertionError as err:
            out, _ = sub.communicate(timeout=30)
            raise AssertionError(f"{err}; submit printed:\n{out}") from None
        # Across keys the mesh keeps no order (a restarted peer changes the routes): the
        # summary may come just after the terminal event, as the client allows for. Up to 5 s
        # more (within the 60), and not a failure here if it does not: the tests that need it
        # say so.
        try:
            until(summed_up, min(5.0, started + 60 - time.monotonic()),
                  f"the summary of {mission_id} after its terminal event", poll=0)
        except AssertionError:
            pass
        out, _ = sub.communicate(timeout=30)
        assert terminal is not None, out
        # The supervisor restarts it: a new instance comes up.
        until(lambda: current_pid(bus, victim) != pid, 30,
              f"{victim} restarted (an instance other than pid {pid})", poll=0.2)
    return terminal, summary, out, pid


def recording_entries(system: System, mission_id: str):
    folder = Path(system.env["FLYALONG_RECORDINGS"])
    return [e for e in listing(folder) if e.mission_id == mission_id]


def test_planner_killed_mid_mission_the_mission_flies_on(system, tmp_path, paper_spec):
    e, summary, out, _ = fly_and_kill(system, tmp_path, paper_spec, "kill-planner", "planner")
    assert (e.kind, e.verdict) == ("completed", "safe"), out
    assert summary is not None and summary.status == "completed"


def test_monitor_killed_mid_mission_the_mission_flies_on(system, tmp_path, paper_spec):
    e, _, out, _ = fly_and_kill(system, tmp_path, paper_spec, "kill-monitor", "monitor")
    assert (e.kind, e.verdict) == ("completed", "safe"), out


def test_collision_killed_mid_mission_the_verdict_is_unchecked_never_safe(system, tmp_path, paper_spec):
    e, summary, out, _ = fly_and_kill(system, tmp_path, paper_spec, "kill-collision", "collision")
    assert (e.kind, e.verdict) == ("completed", "unchecked"), out
    assert summary is not None
    c = summary.collision
    # The restarted service asked the planner for the spec and checked what came after it.
    assert 0 < c.states_checked < summary.states, c
    assert c.checked_from is not None and c.checked_from > 0
    assert c.detail.startswith(f"{c.states_checked} of {summary.states} states checked, from t=")
    assert "collision verdict: UNCHECKED" in out and c.detail in out


def test_recorder_killed_mid_mission_the_cut_file_is_recoverable_and_the_gap_is_said(
        system, tmp_path, paper_spec):
    e, _, out, _ = fly_and_kill(system, tmp_path, paper_spec, "kill-recorder", "recorder")
    assert (e.kind, e.verdict) == ("completed", "safe"), out

    def whole_again():
        entries = recording_entries(system, "kill-recorder")
        return entries if any(x.status == "completed" and x.state == "ok" for x in entries) else None

    entries = until(whole_again, 30, "a whole recording of kill-recorder's completed mission "
                    "(by the restarted recorder)", poll=0.5)
    cut = [x for x in entries if x.state == "truncated"]  # the killed recorder's
    later = [x for x in entries if x.state == "ok"]
    assert len(cut) == 1 and len(later) == 1, entries
    # The restarted recorder's file: the spec and plan asked for, the gap in its metadata.
    assert later[0].gap.startswith("no states before t="), later[0]
    r = system.run("recordings", str(Path(system.env["FLYALONG_RECORDINGS"])))
    assert "[no states before t=" in r.stdout and "[truncated]" in r.stdout, r.stdout
    r = system.run("recover", str(cut[0].path), "-o", str(tmp_path / "saved.mcap"))
    assert r.returncode == 0, r.stderr


def test_viewer_killed_mid_mission_the_mission_flies_on(system, tmp_path, paper_spec):
    e, _, out, _ = fly_and_kill(system, tmp_path, paper_spec, "kill-viewer", "viewer")
    assert (e.kind, e.verdict) == ("completed", "safe"), out


def test_specs_published_while_the_planner_restarts_are_all_answered(system, tmp_path, paper_spec):
    """kill -9 of the planner, then missions submitted while it is down: `flyalong submit`
    sends each spec again until a planner acknowledges it, so every one is answered."""
    short = short_paper(paper_spec, rate_hz=200.0)
    with system.bus() as bus:
        pid = current_pid(bus, "planner")
        os.kill(pid, signal.SIGKILL)
        subs = []
        for i in range(3):
            spec = short.model_copy(update={"id": f"while-down-{i}", "realtime_factor": float("inf")})
            f = tmp_path / f"{spec.id}.yaml"
            f.write_text(yaml.safe_dump(spec.model_dump(mode="json", exclude_none=True)))
            subs.append(subprocess.Popen(system.cli("submit", str(f)), env=system.env, text=True,
                                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT))
        outs = [p.communicate(timeout=120)[0] for p in subs]
        assert current_pid(bus, "planner") != pid
    for i, (p, out) in enumerate(zip(subs, outs, strict=True)):
        assert p.returncode == 0, out
        assert f"while-down-{i} accepted" in out and f"while-down-{i} completed" in out
