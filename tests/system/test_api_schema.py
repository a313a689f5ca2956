"""schemathesis against the API's own OpenAPI document: every operation, a few hundred
generated requests; no 5xx, and every response (status, content type, headers, body) is one
the document declares. A stand-in planner on the bus ends every mission at once (failed,
invalid), so that event streams end and the waiting queue never fills."""

from __future__ import annotations

import json
import subprocess
import sys
import threading
from pathlib import Path

import pytest
import schemathesis
from hypothesis import HealthCheck, given, settings
from schemathesis import checks

from services.messages import mission_event
from tests.support.api_process import ApiProcess

pytestmark = pytest.mark.system  # a real API process

TOKEN = "schema-token"
CHECKS = [checks.not_a_server_error, checks.status_code_conformance, checks.content_type_conformance,
          checks.response_headers_conformance, checks.response_schema_conformance]


@pytest.fixture(scope="module")
def api_schema(tmp_path_factory):
    api = ApiProcess(f"sqlite:///{tmp_path_factory.mktemp('schema') / 'api.db'}", token=TOKEN).start()
    stop = threading.Event()
    with api.bus() as bus:
        bus.token("planner", "stand-in")
        specs = bus.subscribe(bus.keys.all_missions("spec"))

        def reject() -> None:
            while not stop.is_set():
                item = specs.get(timeout=0.1)
                if item is None:
                    continue
                parsed = bus.keys.parse_mission(item.key)
                if parsed:
                    bus.put(bus.keys.mission(parsed[0], "events"),
                            mission_event(parsed[0], "failed", "planner/stand-in", reason="invalid",
                                          detail="rejected by the schema test's stand-in planner"))

        t = threading.Thread(target=reject, daemon=True)
        t.start()
        try:
            yield schemathesis.openapi.from_url(f"{api.url}/openapi.json")
        finally:
            stop.set()
            t.join(timeout=5)
            api.stop()


EXAMPLES = 60  # per operation: about 1,300 requests in all
# Streams that never end by design (every mission's changes, for a live table): a generated
# request would wait forever. Its messages are checked in test_dashboard_api.py.
ENDLESS = {"GET /events"}


def test_every_response_is_declared(api_schema):
    # Driven by hand (schemathesis' pytest plugin does not load under pytest 9): each operation
    # gets its own hypothesis run, and every failing operation is reported, not only the first.
    failures: dict[str, str] = {}
    calls = 0
    operations = [result.ok() for result in api_schema.get_all_operations()]
    assert len(operations) >= 15
    for operation in operations:
        if operation.label in ENDLESS:
            continue

        @settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=list(HealthCheck),
                  database=None)
        @given(case=operation.as_strategy())
        def run(case) -> None:
            nonlocal calls
            calls += 1
            case.call_and_validate(headers={"Authorization": f"Bearer {TOKEN}"}, checks=CHECKS,
                                   timeout=30)

        try:
            run()
        except Exception as err:  # noqa: BLE001 - schemathesis' failure groups, hypothesis' errors
            failures[operation.label] = str(err)[:3000]
    assert not failures, "\n\n".join(f"{k}:\n{v}" for k, v in failures.items())
    print(f"schemathesis: {calls} requests over {len(operations)} operations")
    assert calls >= 800


def test_created_missions_and_sweeps_are_followed_through_their_links(api_schema, tmp_path):
    """The OpenAPI links of POST /missions and POST /sweeps (services/api/links.py) drive
    schemathesis' stateful phase: create, then read, follow, cancel, download, delete what was
    created. Run by schemathesis' own runner (its CLI), which starts a scenario afresh where
    the server's state makes a replay differ, as it must against a server that keeps state."""
    schema = api_schema.raw_schema
    post = schema["paths"]["/missions"]["post"]["responses"]["202"]["links"]
    assert {"GetMission", "CancelMission", "MissionRecording", "DeleteMission"} <= set(post)
    assert "GetSweep" in schema["paths"]["/sweeps"]["post"]["responses"]["202"]["links"]
    url = api_schema.location
    har = tmp_path / "calls.har"
    out = subprocess.run(
        [str(Path(sys.executable).with_name("schemathesis")), "run", url, "--phases", "stateful",
         "--checks", ",".join(c.__name__ for c in CHECKS), "--max-examples", "100",
         "-H", f"Authorization: Bearer {TOKEN}", "--exclude-path", "/events",
         "--request-timeout", "30", "--report", "har", "--report-har-path", str(har),
         "--seed", "3", "--no-color"],
        capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert out.returncode == 0, out.stdout[-6000:] + out.stderr[-2000:]
    entries = json.loads(har.read_text())["log"]["entries"]
    calls = [(e["request"]["method"], e["request"]["url"], e["response"]["status"]) for e in entries]
    created = {json.loads(e["response"]["content"]["text"])["id"] for e in entries
               if e["request"]["method"] == "POST" and e["request"]["url"].endswith("/missions")
               and e["response"]["status"] == 202}

    def found(e: dict) -> bool:
        """The call reached the mission: answered, or refused for what the mission has not yet
        (a summary before its end: 404 `no-summary`), not 404 `not-found`."""
        if e["response"]["status"] != 404:
            return True
        text = e["response"].get("content", {}).get("text") or "{}"
        return json.loads(text).get("type") != "/problems/not-found"

    followed = [e for e in entries if any(f"/missions/{mid}" in e["request"]["url"] for mid in created)
                and found(e)]
    print(f"schemathesis stateful: {len(calls)} calls, {len(created)} missions created, "
          f"{len(followed)} calls on one of them")
    # Links were followed to the missions created, and found them.
    assert created and followed, sorted({(m, u.split("?")[0], st) for m, u, st in calls})[:40]
