"""`flyalong up`: every service as its own OS process on this machine, watched.

The supervisor opens the seed session (the port the other peers connect to first), starts
the services, waits for their liveliness tokens, and restarts one that dies. Ctrl-C (or
SIGTERM) stops them all: SIGTERM first, SIGKILL for any still running after a grace period.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field

from services.bus import Bus, BusConfig, Liveliness
from services.bus.runner import log

SERVICES = ("planner", "kinematics", "monitor", "collision", "recorder", "viewer", "api")
GRACE = 5.0


@dataclass
class Child:
    name: str
    process: subprocess.Popen
    restarts: int = 0
    instances: set[str] = field(default_factory=set)


def service_command(name: str) -> list[str]:
    return [sys.executable, "-m", "services.cli", "service", name]


class Supervisor:
    def __init__(self, config: BusConfig, services: tuple[str, ...] = SERVICES,
                 restart: bool = True) -> None:
        self.config = config
        self.services = services
        self.restart = restart
        self.children: dict[str, Child] = {}
        self.stop = threading.Event()
        self.bus: Bus | None = None

    def start(self, name: str) -> subprocess.Popen:
        env = {**os.environ, "FLYALONG_ZENOH_MODE": self.config.mode,
               "FLYALONG_ZENOH_CONNECT": ",".join(self.config.connect),
               "FLYALONG_ZENOH_LISTEN": ",".join(self.config.listen),
               "FLYALONG_PREFIX": self.config.prefix}
        # Own process group: a Ctrl-C in the terminal reaches the supervisor, which then
        # stops the children in order, rather than all of them at once.
        return subprocess.Popen(service_command(name), env=env, start_new_session=True)

    def up(self, timeout: float = 30.0) -> dict[str, list[str]]:
        self.bus = Bus(self.config.seed())
        lv = self.bus.watch_services()
        for name in self.services:
            self.children[name] = Child(name, self.start(name))
        deadline = time.monotonic() + timeout
        while not all(c.instances for c in self.children.values()):
            if time.monotonic() > deadline:
                missing = [n for n, c in self.children.items() if not c.instances]
                self.down()
                raise RuntimeError(f"services did not come up within {timeout:g} s: {missing}")
            for c in self.children.values():
                if c.process.poll() is not None:
                    self.down()
                    raise RuntimeError(f"service {c.name} exited with code {c.process.returncode} "
                                       "while starting")
            self._drain(lv, 0.1)
        self.liveliness = lv
        return {n: sorted(c.instances) for n, c in self.children.items()}

    def _drain(self, lv, timeout: float) -> None:
        item = lv.get(timeout=timeout)
        while item is not None:
            if isinstance(item, Liveliness) and item.service in self.children:
                group = self.children[item.service].instances
                (group.add if item.alive else group.discard)(item.instance)
            item = lv.get(timeout=0)

    def watch(self) -> None:
        """Until stopped: restart any service that exits."""
        while not self.stop.is_set():
            self._drain(self.liveliness, 0.2)
            for c in self.children.values():
                code = c.process.poll()
                if code is not None and not self.stop.is_set():
                    old = c.process.pid
                    if self.restart:
                        c.process = self.start(c.name)
                        c.restarts += 1
                    log("up", f"{c.name} (pid {old}) exited with code {code}"
                        + (f"; restarted as pid {c.process.pid}" if self.restart else ""))

    def down(self) -> None:
        self.stop.set()
        for c in self.children.values():
            if c.process.poll() is None:
                c.process.send_signal(signal.SIGTERM)
        deadline = time.monotonic() + GRACE
        for c in self.children.values():
            try:
                c.process.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                c.process.kill()
                c.process.wait()
        if self.bus is not None:
            self.bus.close()
            self.bus = None

    def table(self) -> list[str]:
        lines = [f"{'service':<12} {'pid':>7}  instance"]
        for c in self.children.values():
            lines.append(f"{c.name:<12} {c.process.pid:>7}  {', '.join(sorted(c.instances))}")
        return lines
