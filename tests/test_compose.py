"""compose.yaml: every service runs a real `flyalong` command, all connected to the router."""

from __future__ import annotations

import yaml

from services.bus import load_config
from services.cli import SERVICES, build_parser

from .conftest import ROOT

NOT_FLYALONG = ("postgres",)  # the API's database: an image of its own


def compose() -> dict:
    return yaml.safe_load((ROOT / "compose.yaml").read_text())


def test_every_service_has_a_container_and_every_command_parses():
    services = compose()["services"]
    assert set(services) == {"router", *NOT_FLYALONG, *SERVICES}
    parser = build_parser()
    for name, svc in services.items():
        if name in NOT_FLYALONG:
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
