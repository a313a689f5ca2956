"""compose.yaml: every service runs a real `flyalong` command, all connected to the router."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
import yaml

from services.bus import load_config
from services.cli import SERVICES, build_parser
from tests.support.paths import ROOT

NOT_FLYALONG = ("postgres",)  # the API's database: an image of its own
RAY = ("ray-head", "ray-worker")  # the sweeps' Ray cluster: Flyalong's image, Ray's command


def compose() -> dict:
    return yaml.safe_load((ROOT / "compose.yaml").read_text())


def test_every_service_has_a_container_and_every_command_parses():
    services = compose()["services"]
    assert set(services) == {"router", *NOT_FLYALONG, *RAY, *SERVICES}
    parser = build_parser()
    for name, svc in services.items():
        if name in NOT_FLYALONG or name in RAY:
            continue
        argv = svc["command"]
        assert argv[0] == "flyalong", name
        args = parser.parse_args(argv[1:])  # exits (fails the test) on an unknown command
        if name == "router":
            assert args.command == "router" and args.listen == "tcp/0.0.0.0:7447"
        else:
            assert (args.command, args.name) == ("service", name)


def test_clients_reach_the_router_by_its_service_name():
    services = compose()["services"]
    for name, svc in services.items():
        if name == "router" or name in NOT_FLYALONG:
            continue
        env = {k: str(v) for k, v in svc["environment"].items()}
        config = load_config(env)
        assert config.mode == "client" and config.connect == ("tcp/router:7447",), name
        assert "router" in svc["depends_on"]


def test_the_image_builds_from_the_repository():
    docker = (ROOT / "Dockerfile").read_text()
    assert "pip install --no-cache-dir ." in docker
    assert "ENV FLYALONG_MODELS=/app/models" in docker
    for path in ("services", "models", "pyproject.toml"):
        assert (ROOT / path).exists()
        assert path in docker


def test_the_api_keeps_its_missions_in_the_postgres_container():
    from services.api.config import load_api_config

    services = compose()["services"]
    env = {k: str(v) for k, v in services["api"]["environment"].items()}
    env["FLYALONG_API_TOKEN"] = "x"
    config = load_api_config(env)
    assert config.database_url.startswith("postgresql+psycopg://flyalong:flyalong@postgres:5432/")
    assert "postgres" in services["api"]["depends_on"]
    assert services["postgres"]["environment"]["POSTGRES_DB"] == config.database_url.rsplit("/", 1)[1]
    assert services["api"]["volumes"] == services["recorder"]["volumes"]


def test_the_secure_override_gives_every_client_tls_a_user_and_the_shipped_config():
    secure = yaml.safe_load((ROOT / "compose.secure.yaml").read_text())["services"]
    assert set(secure) == set(compose()["services"]) - set(NOT_FLYALONG)  # the database is off the bus
    router = secure["router"]
    assert build_parser().parse_args(router["command"][1:]).listen == "tls/0.0.0.0:7447"
    assert router["environment"]["FLYALONG_CONFIG"] == "/etc/flyalong/bus/router-secure.yaml"
    for name, svc in secure.items():
        if name == "router":
            continue
        env = {k: str(v) for k, v in svc["environment"].items()}
        assert env["FLYALONG_CONFIG"] == "/etc/flyalong/bus/client-secure.yaml", name
        assert env["FLYALONG_ZENOH_USER"] == "flyalong-service", name
        assert env["FLYALONG_ZENOH_CONNECT"] == "tls/router:7447", name
        assert any(v.startswith("./deploy/bus:/etc/flyalong/bus") for v in svc["volumes"]), name


def ray_start_options(argv: list[str]) -> dict:
    """What Ray's own command line (click) reads from `ray start ARGV`, without starting
    anything: a renamed or removed option fails here. In a child process: importing Ray's CLI
    takes seconds, and it subclasses subprocess.Popen, which the tier check replaces."""
    code = ("import json, sys; from ray.scripts.scripts import start; "
            "print(json.dumps(start.make_context('start', sys.argv[1:]).params, default=str))")
    r = subprocess.run([sys.executable, "-c", code, *argv], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout.strip().splitlines()[-1])


@pytest.mark.system  # a child process reads the commands with Ray's CLI
def test_the_ray_cluster_parses_with_rays_own_cli_and_the_api_joins_it():
    services = compose()["services"]
    head, worker, api = services["ray-head"], services["ray-worker"], services["api"]
    for svc in (head, worker):
        assert svc["command"][:2] == ["ray", "start"] and svc["image"] == services["api"]["image"]
    h = ray_start_options(head["command"][2:])
    w = ray_start_options(worker["command"][2:])
    assert h["head"] and h["block"] and h["num_cpus"] == 0  # the head schedules, workers run
    assert not w["head"] and w["block"] and w["address"] == f"ray-head:{h['port']}"
    assert api["environment"]["RAY_ADDRESS"] == f"ray-head:{h['port']}" and "ray-head" in api["depends_on"]
    # One token for every node and the API (Ray's token authentication), and the same
    # recordings folder at the same path: a run writes where the API serves it from.
    for svc in (head, worker, api):
        assert svc["environment"]["RAY_AUTH_MODE"] == "token"
        assert svc["environment"]["RAY_AUTH_TOKEN"] == head["environment"]["RAY_AUTH_TOKEN"]
        assert svc["volumes"] == services["recorder"]["volumes"]
        assert svc["environment"]["FLYALONG_RECORDINGS"] == "/data/recordings"

SCALABLE = ("planner", "kinematics", "collision", "recorder")  # several instances, one per mission


def test_the_live_services_scale_with_names_of_their_own():
    """`docker compose up --scale kinematics=3`: a container's hostname is its own id, and
    an instance is named <hostname>-<pid> (the pid is the same in every container), so the
    scalable services must not pin a hostname, a container name or a host port."""
    services = compose()["services"]
    for name in SCALABLE:
        svc = services[name]
        for pinned in ("hostname", "container_name", "ports"):
            assert pinned not in svc, (name, pinned)
        assert svc.get("deploy", {}).get("replicas", 1) >= 1


def test_instance_names_differ_between_containers_with_the_same_pid(monkeypatch):
    import os
    import socket

    from services.messages import instance_name

    monkeypatch.setattr(os, "getpid", lambda: 1)
    names = set()
    for host in ("3f2a9c1b7d4e", "8e1d0c6a2b5f", "a0b1c2d3e4f5"):  # container ids as hostnames
        monkeypatch.setattr(socket, "gethostname", lambda host=host: host)
        names.add(instance_name())
    assert names == {"3f2a9c1b7d4e-1", "8e1d0c6a2b5f-1", "a0b1c2d3e4f5-1"}
