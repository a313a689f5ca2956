"""`flyalong up`: every service as its own OS process on this machine, watched.

The supervisor opens the seed session (the port the other peers connect to first), starts
the services, waits until each one is up (its liveliness token) or left down, and restarts one
that dies. Ctrl-C (or SIGTERM) stops them all: SIGTERM first, SIGKILL for any still running
after a grace period. If the supervisor itself dies, however it dies, the kernel sends every
service SIGTERM (Linux's parent-death signal, see follow_supervisor).

Restarts. A service that ran for HEALTHY seconds or more and then exited is restarted at once.
One that exits sooner failed its start: it is restarted after 1, 2, 4, 8 s, and after
MAX_FAILURES such failures in a row it is left down with one message naming it, its exit code
and its last lines of stderr (a port in use, a bad setting: restarting does not fix those).
"""

from __future__ import annotations

import collections
import ctypes
import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field

from services.bus import Bus, BusConfig, Liveliness
from services.bus.logs import log
from services.registry import NAMES as SERVICES
from services.settings import Settings, variable

GRACE = 5.0
HEALTHY = 10.0  # s: a service that ran this long had started fine; sooner is a failed start
MAX_FAILURES = 5  # failed starts in a row before a service is left down
BACKOFF = 1.0  # s before the first restart after a failed start, doubled after each one
STDERR_LINES = 3  # lines of a service's stderr quoted when it is left down
SUPERVISOR_PID = variable("SUPERVISOR_PID")  # tells a service which process it dies with
PR_SET_PDEATHSIG = 1  # <linux/prctl.h>


@dataclass
class Child:
    name: str
    process: subprocess.Popen | None = None  # None while waiting to be restarted, or left down
    started: float = 0.0  # monotonic time of the last start
    restarts: int = 0
    failures: int = 0  # failed starts in a row
    retry_at: float | None = None  # when to start it again after a failed start
    down: bool = False  # left down after MAX_FAILURES failed starts
    instances: set[str] = field(default_factory=set)
    stderr: collections.deque[str] = field(default_factory=lambda: collections.deque(maxlen=STDERR_LINES))
    reader: threading.Thread | None = None


def service_command(name: str) -> list[str]:
    return [sys.executable, "-m", "services.cli", "service", name]


def follow_supervisor() -> None:
    """In a service started by `flyalong up`: ask the kernel for SIGTERM when the supervisor
    dies, so that a `kill -9` of it leaves no service behind.

    Done here, in the service, rather than in a preexec_fn: Python runs a preexec_fn between
    fork and exec, which is not safe in a process with threads (the supervisor has Zenoh's and
    its stderr readers). The signal is tied to the thread that started the process (the
    supervisor starts every service from its main thread). If the supervisor died before the
    prctl, this process already has another parent and nobody would signal it: stop now."""
    parent = Settings.from_env().SUPERVISOR_PID
    if parent is None or not sys.platform.startswith("linux"):
        return
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.prctl(PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0) != 0:
        err = ctypes.get_errno()
        raise OSError(err, f"prctl(PR_SET_PDEATHSIG): {os.strerror(err)}")
    if os.getppid() != parent:
        os.kill(os.getpid(), signal.SIGTERM)


class Supervisor:
    def __init__(self, config: BusConfig, services: tuple[str, ...] = SERVICES,
                 restart: bool = True) -> None:
        self.config = config
        self.services = services
        self.restart = restart
        self.children: dict[str, Child] = {}
        self.stop = threading.Event()
        self.bus: Bus | None = None

    def start(self, c: Child) -> subprocess.Popen:
        env = {**os.environ, variable("ZENOH_MODE"): self.config.mode,
               variable("ZENOH_CONNECT"): ",".join(self.config.connect),
               variable("ZENOH_LISTEN"): ",".join(self.config.listen),
               variable("PREFIX"): self.config.prefix, SUPERVISOR_PID: str(os.getpid())}
        # Own session: a Ctrl-C in the terminal reaches the supervisor, which then stops the
        # children in order, rather than all of them at once. stderr comes through a pipe so
        # that the last lines of a service that cannot start can be quoted.
        c.process = subprocess.Popen(service_command(c.name), env=env, start_new_session=True,
                                     stderr=subprocess.PIPE, text=True, errors="replace")
        c.started = time.monotonic()
        c.retry_at = None
        c.stderr = collections.deque(maxlen=STDERR_LINES)
        c.reader = threading.Thread(target=_forward, args=(c.process, c.stderr), daemon=True)
        c.reader.start()
        return c.process

    def up(self, timeout: float = 30.0) -> dict[str, list[str]]:
        """Start every service; return once each one is up or left down. `timeout` bounds
        how long one start may run without declaring its token."""
        self.bus = Bus(self.config.seed())
        self.liveliness = self.bus.watch_services()
        try:
            for name in self.services:
                self.children[name] = Child(name)
                self.start(self.children[name])
            while not all(c.instances or c.down for c in self.children.values()):
                if self.stop.is_set():
                    raise RuntimeError("stopped while starting")
                self._drain(0.1)
                self._tend()
                for c in self.children.values():
                    if c.process is not None and not c.instances and \
                            time.monotonic() - c.started > timeout:
                        raise RuntimeError(f"service {c.name} did not come up within {timeout:g} s")
            if all(c.down for c in self.children.values()):
                raise RuntimeError("no service could start")
        except BaseException:
            self.down()
            raise
        return {n: sorted(c.instances) for n, c in self.children.items()}

    def _drain(self, timeout: float) -> None:
        item = self.liveliness.get(timeout=timeout)
        while item is not None:
            if isinstance(item, Liveliness) and item.service in self.children:
                group = self.children[item.service].instances
                (group.add if item.alive else group.discard)(item.instance)
            item = self.liveliness.get(timeout=0)

    def _tend(self) -> None:
        """Restart what exited, by the rules in the module docstring. Called from the main
        thread only: a service's parent-death signal fires when the thread that started it ends."""
        now = time.monotonic()
        for c in self.children.values():
            if self.stop.is_set() or c.down:
                continue
            if c.process is None:
                if c.retry_at is not None and now >= c.retry_at:
                    new = self.start(c)
                    c.restarts += 1
                    log("up", f"{c.name} restarted as pid {new.pid}")
                continue
            code = c.process.poll()
            if code is None:
                continue
            old, ran = c.process.pid, now - c.started
            if c.reader is not None:
                c.reader.join(timeout=1.0)  # its last lines of stderr
            said = f"{c.name} (pid {old}) exited with code {code} after {ran:.1f} s"
            if not self.restart:
                c.process, c.down = None, True
                log("up", said)
            elif ran >= HEALTHY:
                c.failures = 0
                new = self.start(c)
                c.restarts += 1
                log("up", f"{said}; restarted as pid {new.pid}")
            else:
                c.failures += 1
                c.process = None
                if c.failures >= MAX_FAILURES:
                    c.down = True
                    last = "".join(f"\n    {line}" for line in c.stderr) or " (none)"
                    log("up", f"{c.name} failed to start {c.failures} times in a row (last exit "
                        f"code {code}); left down, not restarted again. Its last stderr:{last}")
                else:
                    delay = BACKOFF * 2 ** (c.failures - 1)
                    c.retry_at = now + delay
                    log("up", f"{said} (failed start {c.failures} of {MAX_FAILURES}); "
                        f"restarting in {delay:g} s")

    def watch(self) -> None:
        """Until stopped: restart any service that exits."""
        while not self.stop.is_set():
            self._drain(0.2)
            self._tend()

    def down(self) -> None:
        self.stop.set()
        running = [c.process for c in self.children.values() if c.process is not None]
        for p in running:
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        deadline = time.monotonic() + GRACE
        for p in running:
            try:
                p.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        for c in self.children.values():
            if c.reader is not None:
                c.reader.join(timeout=1.0)  # their last words reach the terminal
        if self.bus is not None:
            self.bus.close()
            self.bus = None

    def table(self) -> list[str]:
        lines = [f"{'service':<12} {'pid':>7}  instance"]
        for c in self.children.values():
            pid = str(c.process.pid) if c.process is not None else "-"
            where = "down (see above)" if c.down else ", ".join(sorted(c.instances))
            lines.append(f"{c.name:<12} {pid:>7}  {where}")
        return lines


def _forward(process: subprocess.Popen, last: collections.deque[str]) -> None:
    """Copy a service's stderr to ours, line by line, keeping its last lines."""
    assert process.stderr is not None
    for line in process.stderr:
        sys.stderr.write(line)
        sys.stderr.flush()
        if line.strip():
            last.append(line.rstrip("\n"))
    process.stderr.close()
