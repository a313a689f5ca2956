"""schemathesis against the API's own OpenAPI document: every operation, a few hundred
generated requests; no 5xx, and every response (status, content type, headers, body) is one
the document declares. A stand-in planner on the bus ends every mission at once (failed,
invalid), so that event streams end and the waiting queue never fills."""

from __future__ import annotations

import threading

import pytest
import schemathesis
from hypothesis import HealthCheck, given, settings
from schemathesis import checks

from services.messages import mission_event

from .api_process import ApiProcess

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


class _Statefully:
    """What every step of the stateful run sends and checks."""

    def before_call(self, case) -> None:
        case.headers = {**(case.headers or {}), "Authorization": f"Bearer {TOKEN}"}

    def get_call_kwargs(self, case) -> dict:
        return {"timeout": 30}

    def validate_response(self, response, case, additional_checks=None, **kwargs) -> None:
        case.validate_response(response, checks=CHECKS, transport_kwargs=kwargs)


def test_created_missions_and_sweeps_are_followed_through_their_links(api_schema):
    """The OpenAPI links of POST /missions and POST /sweeps (services/api/links.py) drive
    sequences: create, then read, follow, cancel, download, delete what was created."""
    schema = api_schema.raw_schema
    post = schema["paths"]["/missions"]["post"]["responses"]["202"]["links"]
    assert {"GetMission", "CancelMission", "MissionRecording", "DeleteMission"} <= set(post)
    assert "GetSweep" in schema["paths"]["/sweeps"]["post"]["responses"]["202"]["links"]
    machine = api_schema.as_state_machine()
    steps: list[str] = []

    class Machine(_Statefully, machine):  # type: ignore[misc, valid-type]
        def after_call(self, response, case) -> None:
            steps.append(f"{case.method} {case.path} {response.status_code}")

    Machine.run(settings=settings(max_examples=100, stateful_step_count=8, deadline=None,
                                  suppress_health_check=list(HealthCheck), database=None))
    created = sum(s == "POST /missions 202" for s in steps)
    followed = [s for s in steps if " /missions/{" in s and not s.endswith(" 404")]
    print(f"schemathesis stateful: {len(steps)} calls, {created} missions created, "
          f"{len(followed)} calls on one of them")
    # Links were followed to the missions created: calls on them found them (not only 404s).
    assert created and followed, sorted(set(steps))
