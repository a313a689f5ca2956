"""The bus across hosts, secured with Zenoh's own TLS, passwords and access control, as shipped
in deploy/bus/ (docs/security.md): real sessions on loopback against a router configured from
those very files. A client without the credentials can neither publish a spec nor read states;
an observer reads but cannot submit; a service does everything."""

from __future__ import annotations

import subprocess
import time
from pathlib import Path

import pytest

from services.bus import Bus, BusUnreachable, load_config
from services.messages import MissionEvent, mission_event
from tests.support.paths import ROOT
from tests.support.system import free_port

pytestmark = pytest.mark.system
USERS = {"flyalong-service": "svc-pw", "flyalong-operator": "op-pw", "flyalong-observer": "obs-pw"}


def openssl(*args: str, cwd: Path) -> None:
    subprocess.run(["openssl", *args], cwd=cwd, check=True, capture_output=True)


@pytest.fixture(scope="module")
def deployment(tmp_path_factory) -> dict[str, Path]:
    """Certificates (a CA, the router's), the password file, and the shipped config files with
    /etc/flyalong pointing here."""
    etc = tmp_path_factory.mktemp("etc-flyalong")
    certs = etc / "certs"
    certs.mkdir()
    openssl("req", "-x509", "-newkey", "rsa:2048", "-nodes", "-keyout", "ca.key", "-out", "ca.pem",
            "-days", "2", "-subj", "/CN=flyalong-test-ca", cwd=certs)
    openssl("req", "-newkey", "rsa:2048", "-nodes", "-keyout", "router.key", "-out", "router.csr",
            "-subj", "/CN=localhost", cwd=certs)
    (certs / "ext.cnf").write_text("subjectAltName=DNS:localhost,IP:127.0.0.1\n")
    openssl("x509", "-req", "-in", "router.csr", "-CA", "ca.pem", "-CAkey", "ca.key", "-CAcreateserial",
            "-out", "router.pem", "-days", "2", "-extfile", "ext.cnf", cwd=certs)
    (etc / "users.txt").write_text("".join(f"{u}:{p}\n" for u, p in USERS.items()))
    out = {}
    for name in ("router-secure.yaml", "client-secure.yaml"):
        text = (ROOT / "deploy" / "bus" / name).read_text().replace("/etc/flyalong", str(etc))
        (etc / name).write_text(text)
        out[name] = etc / name
    return out


def client_env(deployment, endpoint: str, user: str | None = None) -> dict[str, str]:
    env = {"FLYALONG_CONFIG": str(deployment["client-secure.yaml"]), "FLYALONG_ZENOH_CONNECT": endpoint}
    if user:
        env.update(FLYALONG_ZENOH_USER=user, FLYALONG_ZENOH_PASSWORD=USERS[user])
    return env


def test_only_who_may_submits_and_reads(deployment):
    endpoint = f"tls/localhost:{free_port()}"
    router = load_config({"FLYALONG_CONFIG": str(deployment["router-secure.yaml"]),
                          "FLYALONG_ZENOH_LISTEN": endpoint})
    with Bus(router) as _router, \
            Bus(load_config(client_env(deployment, endpoint, "flyalong-service"))) as service, \
            Bus(load_config(client_env(deployment, endpoint, "flyalong-operator"))) as operator, \
            Bus(load_config(client_env(deployment, endpoint, "flyalong-observer"))) as observer:
        specs = service.subscribe(service.keys.all_missions("spec"))
        cancels = service.subscribe(service.keys.all_missions("cancel"))
        seen = {who: bus.subscribe(bus.keys.all_missions("events"))
                for who, bus in (("operator", operator), ("observer", observer))}
        time.sleep(1.0)
        event = mission_event("m", "running", "kinematics/1")
        service.put(service.keys.mission("m", "events"), event)
        for who, inbox in seen.items():  # everyone with credentials reads
            item = inbox.get(timeout=5)
            assert item is not None and MissionEvent.model_validate_json(item.payload) == event, who
        operator.put(operator.keys.mission("m", "spec"), b'{"from": "operator"}')
        operator.put(operator.keys.mission("m", "cancel"), b'{"from": "operator"}')
        observer.put(observer.keys.mission("m", "spec"), b'{"from": "observer"}')
        operator.put(operator.keys.mission("m", "state"), b'{"from": "operator"}')  # not theirs
        time.sleep(1.0)
        got = [specs.get(timeout=0.5) for _ in range(3)]
        assert [g.payload for g in got if g is not None] == [b'{"from": "operator"}']
        assert cancels.get(timeout=2).payload == b'{"from": "operator"}'
        # No credentials, a wrong password, or no TLS trust: no session at all.
        for env in (client_env(deployment, endpoint),
                    {**client_env(deployment, endpoint, "flyalong-service"),
                     "FLYALONG_ZENOH_PASSWORD": "guess"},
                    {"FLYALONG_ZENOH_MODE": "client", "FLYALONG_ZENOH_CONNECT": endpoint,
                     "FLYALONG_ZENOH_USER": "flyalong-service", "FLYALONG_ZENOH_PASSWORD": "svc-pw"}):
            with pytest.raises(BusUnreachable):
                Bus(load_config(env), open_timeout=1.0)
