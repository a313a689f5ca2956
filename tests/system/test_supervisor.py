"""`flyalong up` as its users meet it: services die with it, and one that cannot start is
retried with back-off, then left down while the others run. Real processes, real ports."""

from __future__ import annotations

import os
import re
import signal
import socket
import subprocess
import sys
import time

import pytest

from services.supervisor import GRACE, MAX_FAILURES, SERVICES
from tests.support.system import ROOT, System, processes_with

pytestmark = pytest.mark.system  # real `flyalong up` processes


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def test_services_die_with_a_killed_supervisor():
    system = System()
    system.start()
    assert system.proc is not None
    try:
        pids = system.pids()
        assert set(pids) == set(SERVICES) and all(alive(p) for p in pids.values())
        system.proc.kill()  # kill -9: no handler runs, no child is told anything by us
        system.proc.wait()
        killed = time.monotonic()
        # Each service is told (SIGTERM from the kernel) and shuts down as on Ctrl-C: files
        # finished, sessions closed, within the grace `flyalong up` gives it on a normal stop.
        while processes_with(system.endpoint) and time.monotonic() - killed < GRACE:
            time.sleep(0.05)
        left = {name: pid for name, pid in pids.items() if pid in processes_with(system.endpoint)}
        assert not left, f"left running {GRACE:g} s after kill -9 of flyalong up: {left}"
    finally:
        for pid in processes_with(system.endpoint):
            os.kill(pid, signal.SIGKILL)


def test_a_service_that_cannot_start_backs_off_then_is_left_down_while_the_others_run():
    with socket.socket() as blocker:  # someone else has the viewer's port
        blocker.bind(("127.0.0.1", 0))
        blocker.listen()
        port = blocker.getsockname()[1]
        system = System()
        system.env["FLYALONG_VIEWER_PORT"] = str(port)
        # `up` prints its table once every service is up or left down: after 1+2+4+8 s of
        # back-off and five starts of the viewer.
        system.start(timeout=150)
        try:
            lines = list(zip(system.out.times, system.out.lines, strict=False))
            fails = [(t, m) for t, line in lines if (m := re.search(
                r"\[up\] viewer \(pid \d+\) exited with code 1 after [\d.]+ s "
                r"\(failed start (\d) of 5\); restarting in (\d+) s", line))]
            assert [(int(m[1]), int(m[2])) for _, m in fails] == [(1, 1), (2, 2), (3, 4), (4, 8)]
            restarts = [t for t, line in lines if "[up] viewer restarted as pid" in line]
            assert len(restarts) == MAX_FAILURES - 1
            for (failed, m), restarted in zip(fails, restarts, strict=True):
                assert restarted - failed >= 0.9 * int(m[2])  # it waited before trying again
            text = system.read_output()
            final = re.search(r"\[up\] viewer failed to start 5 times in a row \(last exit code 1\); "
                              r"left down, not restarted again\. Its last stderr:\n(.*)\n", text)
            assert final is not None, text
            assert f"port {port} is in use" in final[1]
            assert re.search(r"viewer\s+-\s+down", text)
            # The others came up and stay up; nothing restarts the viewer any more.
            pids = system.pids()
            assert set(pids) == set(SERVICES) - {"viewer"}
            time.sleep(3.0)
            assert system.proc is not None and system.proc.poll() is None
            assert all(alive(p) for p in pids.values())
            assert system.read_output().count("[up] viewer restarted") == MAX_FAILURES - 1
            assert "exited with code" not in system.read_output().replace(text, "")
            assert not re.search(r"\[up\] (?!viewer)\w+ \(pid \d+\) exited", system.read_output())
            # A service that had run fine (the planner, for as long as the viewer's back-off)
            # and then dies is restarted at once, with no back-off.
            os.kill(pids["planner"], signal.SIGKILL)
            deadline = time.monotonic() + 10
            while "[up] planner (pid" not in system.read_output() and time.monotonic() < deadline:
                time.sleep(0.1)
            assert re.search(rf"\[up\] planner \(pid {pids['planner']}\) exited with code -9 after "
                             r"[\d.]+ s; restarted as pid \d+\n", system.read_output())
        finally:
            system.stop()


def test_a_service_whose_supervisor_is_already_gone_stops_at_once():
    # The race: the supervisor dies between starting a service and the service's prctl. The
    # service then has another parent than the one it was told of, and stops by itself.
    code = "from services.supervisor import follow_supervisor; follow_supervisor(); " \
           "import time; time.sleep(30)"
    env = {**os.environ, "FLYALONG_SUPERVISOR_PID": str(os.getpid() + 1_000_000)}
    r = subprocess.run([sys.executable, "-c", code], env=env, cwd=ROOT, timeout=20)
    assert r.returncode == -signal.SIGTERM
