"""Several hosts on one machine, without Docker: each host a network namespace with an address
of its own, all plugged into a switch (a bridge in a namespace of its own), as compose.yaml's
containers are on their network. Services run on a host as `flyalong` processes (`spawn`,
`run`), every one a Zenoh client of the router host. The test's own process can join the
network as a station (`station=True`: a link from its namespace to the switch), so that it
opens a Zenoh session or an HTTP connection to a host itself. A host's link can be cut at
the switch and healed (`cut`, `heal`, `partitioned`): a network partition."""

from __future__ import annotations

import os
import secrets
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager

from tests.support.paths import ROOT
from tests.support.system import Running

# compose.yaml's hosts (the API and the recorder share `ground`)
HOSTS = ("router", "planner", "kinematics", "monitor", "collision", "ground")
STATION = 200  # the station's last address byte (the hosts have 1, 2, ...)


def sh(*args: str) -> None:
    subprocess.run(args, check=True, capture_output=True, text=True)


class Network:
    def __init__(self, hosts: tuple[str, ...] = HOSTS, station: bool = False) -> None:
        self.hosts = hosts
        self.tag = secrets.token_hex(2)
        self.subnet = f"10.231.{int(self.tag, 16) % 250}"
        self.switch = f"fa{self.tag}sw"
        self.ns = {h: f"fa{self.tag}{h[:4]}" for h in hosts}
        self.addr = {h: f"{self.subnet}.{i + 1}" for i, h in enumerate(hosts)}
        self.station = f"{self.subnet}.{STATION}" if station else None
        self.procs: list[Running] = []

    def up(self) -> None:
        sh("ip", "netns", "add", self.switch)
        sh("ip", "-n", self.switch, "link", "add", "br0", "type", "bridge")
        sh("ip", "-n", self.switch, "link", "set", "br0", "up")
        for i, host in enumerate(self.hosts):
            ns = self.ns[host]
            sh("ip", "netns", "add", ns)
            sh("ip", "-n", ns, "link", "set", "lo", "up")
            sh("ip", "-n", ns, "link", "add", "eth0", "type", "veth", "peer", "name", f"p{i}",
               "netns", self.switch)
            sh("ip", "-n", ns, "addr", "add", f"{self.addr[host]}/24", "dev", "eth0")
            sh("ip", "-n", ns, "link", "set", "eth0", "up")
            sh("ip", "-n", self.switch, "link", "set", f"p{i}", "master", "br0", "up")
        if self.station is not None:  # its end goes when the switch's namespace is deleted
            link = f"fa{self.tag}st"
            sh("ip", "link", "add", link, "type", "veth", "peer", "name", "pst",
               "netns", self.switch)
            sh("ip", "addr", "add", f"{self.station}/24", "dev", link)
            sh("ip", "link", "set", link, "up")
            sh("ip", "-n", self.switch, "link", "set", "pst", "master", "br0", "up")

    def port(self, host: str) -> str:
        """The switch's port that `host` is plugged into."""
        return f"p{self.hosts.index(host)}"

    def cut(self, host: str) -> None:
        """Unplug `host` at the switch: nothing goes in or out of it (its end sees no carrier;
        its TCP connections stay open, their packets lost until the link is back)."""
        sh("ip", "-n", self.switch, "link", "set", self.port(host), "down")

    def heal(self, host: str) -> None:
        sh("ip", "-n", self.switch, "link", "set", self.port(host), "up")

    @contextmanager
    def partitioned(self, host: str) -> Iterator[float]:
        """`host` cut off while the block runs, healed at its end (whatever happens): yields
        the monotonic time of the cut."""
        self.cut(host)
        try:
            yield time.monotonic()
        finally:
            self.heal(host)

    def env(self, **extra: str) -> dict[str, str]:
        return {**os.environ, "PYTHONPATH": str(ROOT), "FLYALONG_ZENOH_MODE": "client",
                "FLYALONG_ZENOH_CONNECT": f"tcp/{self.addr['router']}:7447", **extra}

    def spawn(self, host: str, *argv: str, **env: str) -> Running:
        p = Running(["ip", "netns", "exec", self.ns[host], sys.executable, "-m", "services.cli",
                     *argv], self.env(**env), stop_signal=signal.SIGTERM)
        self.procs.append(p)
        return p

    def run(self, host: str, *argv: str, timeout: float = 120) -> subprocess.CompletedProcess:
        return subprocess.run(["ip", "netns", "exec", self.ns[host], sys.executable, "-m",
                               "services.cli", *argv], env=self.env(), cwd=ROOT, text=True,
                              capture_output=True, timeout=timeout)

    def down(self) -> None:
        for p in self.procs:
            if p.proc.poll() is None:
                p.proc.send_signal(signal.SIGTERM)
        for p in self.procs:
            p.stop()
        for ns in [*self.ns.values(), self.switch]:
            subprocess.run(["ip", "netns", "del", ns], capture_output=True)
