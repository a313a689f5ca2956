"""Hostile bodies against a real API process: every endpoint that reads a body answers 4xx
problem+json (never a 5xx, never a dropped connection) and the API answers the next request.
The same documents through the CLI: a message naming the problem, exit 2, no traceback."""

from __future__ import annotations

import subprocess
import sys

import httpx
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.support.api_process import ApiProcess
from tests.support.hostile import CONTENT_TYPES, hostile_document
from tests.support.system import ROOT

pytestmark = pytest.mark.system  # a real API process

BODY_ENDPOINTS = ["/missions", "/sweeps", "/robots"]


@pytest.fixture(scope="module")
def api(tmp_path_factory):
    api = ApiProcess(f"sqlite:///{tmp_path_factory.mktemp('hostile') / 'api.db'}",
                     FLYALONG_API_MAX_WAITING="1000").start()
    try:
        yield api
    finally:
        api.stop()


def _assert_refused(response: httpx.Response, what: str) -> None:
    assert 400 <= response.status_code < 500, (what, response.status_code, response.text[:500])
    assert response.headers["content-type"] == "application/problem+json", what
    problem = response.json()
    assert problem["status"] == response.status_code and problem["title"], what


@pytest.mark.parametrize("path", ["/missions", "/sweeps"])
def test_the_reported_requests_answer_400_naming_the_depth(api: ApiProcess, path: str) -> None:
    with api.client() as client:
        deep = "[" * 100_000 + "]" * 100_000
        r = client.post(path, content=deep, headers={"Content-Type": "application/json"})
        _assert_refused(r, "json")
        assert r.status_code == 400 and r.json()["type"] == "/problems/malformed-body"
        assert "nested 100000 levels deep, at most 64" in r.json()["detail"]
        for depth in (500, 20_000):
            r = client.post(path, content="[" * depth + "]" * depth,
                            headers={"Content-Type": "application/yaml"})
            _assert_refused(r, f"yaml {depth}")
            assert r.status_code == 400 and "nested more than 64 levels deep" in r.json()["detail"]
        assert client.get("/missions", params={"limit": 1}).status_code == 200
    log = "".join(api.output)
    assert "Traceback" not in log and "RecursionError" not in log and "Exception in ASGI" not in log


def test_a_bad_string_is_named_by_its_field(api: ApiProcess) -> None:
    with api.client() as client:
        r = client.post("/missions", content='{"preset": "paper-circle", "overrides": '
                        '{"name": "a\\u0000b"}}', headers={"Content-Type": "application/json"})
        _assert_refused(r, "nul")
        assert r.json()["errors"] == [{"field": "overrides.name",
                                       "message": "a NUL character at position 1 of the text"}]


@settings(max_examples=150, deadline=None, suppress_health_check=list(HealthCheck), database=None)
@given(path=st.sampled_from(BODY_ENDPOINTS), syntax=st.sampled_from(["json", "yaml"]),
       content_type=st.one_of(st.none(), st.sampled_from(CONTENT_TYPES)), data=st.data())
def test_no_hostile_body_gets_a_5xx_or_a_dropped_connection(api: ApiProcess, path: str, syntax: str,
                                                            content_type: str | None,
                                                            data: st.DataObject) -> None:
    body = data.draw(hostile_document(syntax))
    media = content_type if content_type is not None else (
        "application/json" if syntax == "json" else "application/yaml")
    with api.client() as client:  # kept alive across the two requests, as a browser's would be
        r = client.post(path, content=body.encode("utf-8", "surrogatepass"),
                        headers={"Content-Type": media})
        if r.status_code < 400:  # a hostile value the spec can hold (a long name): accepted
            assert path != "/robots" and r.status_code in (200, 202), r.text[:300]
        else:
            _assert_refused(r, f"{path} {media} {body[:200]!r}")
        assert client.get("/missions", params={"limit": 1}).status_code == 200


@settings(max_examples=12, deadline=None, suppress_health_check=list(HealthCheck), database=None)
@given(command=st.sampled_from(["submit", "sweep"]), suffix=st.sampled_from([".json", ".yaml"]),
       data=st.data())
def test_the_cli_names_the_problem_and_exits_2(tmp_path_factory, command: str, suffix: str,
                                               data: st.DataObject) -> None:
    body = data.draw(hostile_document("json" if suffix == ".json" else "yaml"))
    path = tmp_path_factory.mktemp("cli") / f"hostile{suffix}"
    path.write_bytes(body.encode("utf-8", "surrogatepass"))
    # --dry-run: a sweep file that reads is planned and printed, nothing run; submit refuses
    # the file before it looks for a bus (an unreachable one: exit 3 if it ever got that far).
    args = ["sweep", str(path), "--dry-run"] if command == "sweep" else \
        ["submit", str(path)]
    out = subprocess.run([sys.executable, "-m", "services.cli", *args], cwd=ROOT, capture_output=True,
                         text=True, timeout=60, env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin",
                                                     "FLYALONG_DATA": str(path.parent),
                                                     "FLYALONG_ZENOH_CONNECT": "tcp/127.0.0.1:9"})
    assert "Traceback" not in out.stderr, out.stderr
    if out.returncode == 0:  # a hostile value a sweep can hold: planned, not run
        assert command == "sweep" and "dry run" in out.stdout
        return
    assert out.returncode == 2, (out.returncode, out.stderr)
    assert out.stderr.startswith("flyalong: error: ") and str(path) in out.stderr, out.stderr
