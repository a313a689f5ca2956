"""tests/support/system.py's promise: a `flyalong up` that does not come up leaves no process behind,
whether it gives up by itself (a service cannot start) or dies half way (killed)."""

from __future__ import annotations

import os
import signal
import socket
import threading

import pytest

from tests.support.system import System, kill_all_with, processes_with
from tests.support.waits import until

pytestmark = pytest.mark.system


def test_a_system_that_cannot_start_fails_the_start_and_leaves_nothing_running():
    """The only service asked for cannot start (its port is held): `up` backs off, leaves it
    down, has nothing running and gives up (one service down among others is not a failed
    start: tests/system/test_supervisor.py)."""
    s = System(only=("viewer",))
    try:
        with socket.socket() as taken:  # the viewer's port, held: the viewer exits at start
            taken.bind(("127.0.0.1", s.viewer_port))
            taken.listen()
            with pytest.raises(RuntimeError, match="did not come up") as err:
                s.start(timeout=120)
        assert "no service could start" in str(err.value)
        assert processes_with(s.marker) == []
        s.stop()  # and stopping what never came up is no error
    finally:
        kill_all_with(s.marker)  # whatever went wrong, nothing of this test outlives it


def test_up_killed_half_way_through_its_start_leaves_nothing_running():
    """`flyalong up` SIGKILLed (as the OOM killer would) once its services run: the start
    fails, and nothing of it is left running. The services run in sessions of their own; each
    asks the kernel for SIGTERM when `up` dies and stops (one killed before it asked sees it has
    another parent and stops too); what might still run when the start has failed is killed
    by the test's harness, which says so. Which of the two ends a given service is a race
    (how far its start had come), so only the end is asserted: none left."""
    s = System()
    killed: list[int] = []

    def kill_up_once_it_has_children() -> None:
        def children() -> list[int]:
            up = s.proc
            return [p for p in processes_with(s.marker) if up is not None and p != up.pid]

        until(lambda: s.proc is not None and len(children()) >= 2, 60, "up to start its services")
        assert s.proc is not None
        os.kill(s.proc.pid, signal.SIGKILL)
        killed.extend(children())

    killer = threading.Thread(target=kill_up_once_it_has_children)
    killer.start()
    try:
        try:
            with pytest.raises(RuntimeError, match="did not come up"):
                s.start()
        finally:
            killer.join(timeout=90)
        assert len(killed) >= 2  # services were running when up died ...
        assert processes_with(s.marker) == []  # ... and none is now
    finally:
        kill_all_with(s.marker)
