"""compose.yaml's topology for real, without Docker: each service on a host of its own (a
network namespace with its own address), joined by a switch (a bridge in another namespace),
all talking only through the Zenoh router, completing the paper mission."""

from __future__ import annotations

import os
import secrets
import signal
import subprocess
import sys
from collections import Counter
from collections.abc import Iterator

import pytest
import yaml

from services.bus.assign import owner
from services.simulate import run_mission
from tests.support.missions import short_paper
from tests.support.paths import PAPER, ROOT
from tests.support.system import Running

pytestmark = pytest.mark.system

HOSTS = ("router", "planner", "kinematics", "monitor", "collision", "ground")


def sh(*args: str) -> None:
    subprocess.run(args, check=True, capture_output=True, text=True)


class Network:
    def __init__(self) -> None:
        self.tag = secrets.token_hex(2)
        self.subnet = f"10.231.{int(self.tag, 16) % 250}"
        self.switch = f"fa{self.tag}sw"
        self.ns = {h: f"fa{self.tag}{h[:4]}" for h in HOSTS}
        self.addr = {h: f"{self.subnet}.{i + 1}" for i, h in enumerate(HOSTS)}
        self.procs: list[Running] = []

    def up(self) -> None:
        sh("ip", "netns", "add", self.switch)
        sh("ip", "-n", self.switch, "link", "add", "br0", "type", "bridge")
        sh("ip", "-n", self.switch, "link", "set", "br0", "up")
        for i, host in enumerate(HOSTS):
            ns = self.ns[host]
            sh("ip", "netns", "add", ns)
            sh("ip", "-n", ns, "link", "set", "lo", "up")
            sh("ip", "-n", ns, "link", "add", "eth0", "type", "veth", "peer", "name", f"p{i}",
               "netns", self.switch)
            sh("ip", "-n", ns, "addr", "add", f"{self.addr[host]}/24", "dev", "eth0")
            sh("ip", "-n", ns, "link", "set", "eth0", "up")
            sh("ip", "-n", self.switch, "link", "set", f"p{i}", "master", "br0", "up")

    def env(self) -> dict[str, str]:
        return {**os.environ, "PYTHONPATH": str(ROOT), "FLYALONG_ZENOH_MODE": "client",
                "FLYALONG_ZENOH_CONNECT": f"tcp/{self.addr['router']}:7447"}

    def spawn(self, host: str, *argv: str) -> Running:
        p = Running(["ip", "netns", "exec", self.ns[host], sys.executable, "-m", "services.cli",
                     *argv], self.env(), stop_signal=signal.SIGTERM)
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


@pytest.fixture(scope="module")
def network() -> Iterator[Network]:
    net = Network()
    try:
        net.up()
        router = net.spawn("router", "router", "--listen", f"tcp/{net.addr['router']}:7447")
        router.out.wait_for("zenoh router listening", 60)
        for service in ("planner", "kinematics", "monitor", "collision"):
            net.spawn(service, "service", service)
        for p in net.procs[1:]:  # each a client of the router: running once connected to it
            p.out.wait_for("running as", 60)
        yield net
    finally:
        net.down()


def test_hosts_are_separate(network: Network):
    """Sanity of the test bed: a host sees its own address, not the router's, on its link."""
    out = subprocess.run(["ip", "-n", network.ns["planner"], "-4", "addr", "show", "eth0"],
                         capture_output=True, text=True, check=True).stdout
    assert network.addr["planner"] in out and network.addr["router"] not in out


def test_paper_mission_across_hosts_through_the_router(network: Network):
    r = network.run("ground", "submit", str(PAPER), "--rtf", "inf", "--timeout", "90")
    assert r.returncode == 0, r.stdout + r.stderr
    assert "paper-circle completed" in r.stdout and "collision verdict: SAFE" in r.stdout
    services = {line.split("[")[1].split("/")[0] for line in r.stdout.splitlines() if "[" in line}
    assert {"planner", "kinematics"} <= services
    # Every service process is still up.
    assert all(p.proc.poll() is None for p in network.procs)


def test_missions_shared_by_kinematics_instances_on_two_hosts(network: Network, tmp_path,
                                                              paper_spec):
    """A second kinematics instance on another host: four missions submitted at once are each
    flown once, by the instance rendezvous hashing names, and both fly."""
    first = next(p for p in network.procs if p.proc.args[-1] == "kinematics")
    second = network.spawn("ground", "service", "kinematics")
    second.out.wait_for("running as", 60)
    names = [p.out.wait_for(lambda line: "running as kinematics/" in line, 5)
             .split("running as kinematics/")[1].split()[0] for p in (first, second)]
    batches = ([f"two-{n}-{i}" for i in range(4)] for n in range(1000))
    ids = next(b for b in batches if len({owner(m, names) for m in b}) == 2)  # both get work
    spec = short_paper(paper_spec)
    expected = run_mission(spec.model_copy(update={"realtime_factor": float("inf")})).summary
    path = tmp_path / "short.yaml"
    path.write_text(yaml.safe_dump(spec.model_dump(mode="json", exclude_none=True)))
    subs = [network.spawn("ground", "submit", str(path), "--id", m, "--rtf", "inf",
                          "--timeout", "90") for m in ids]
    flew = Counter()
    for m, sub in zip(ids, subs, strict=True):
        out = sub.wait(timeout=120)
        assert sub.proc.returncode == 0, out
        running = [line for line in out.splitlines() if line.startswith(f"{m} running ")]
        assert len(running) == 1, out
        assert f"[kinematics/{owner(m, names)}]" in running[0], (names, out)
        flew[owner(m, names)] += 1
        assert f", {expected.states} states" in out, out  # each state flown once
    assert len(flew) == 2
