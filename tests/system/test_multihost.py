"""compose.yaml's topology for real, without Docker: each service on a host of its own (a
network namespace with its own address), joined by a switch (a bridge in another namespace),
all talking only through the Zenoh router, completing the paper mission."""

from __future__ import annotations

import subprocess
from collections import Counter
from collections.abc import Iterator

import pytest
import yaml

from services.bus.assign import owner
from services.simulate import run_mission
from tests.support.hosts import Network
from tests.support.missions import short_paper
from tests.support.paths import PAPER

pytestmark = pytest.mark.system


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
