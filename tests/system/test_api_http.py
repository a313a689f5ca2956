"""The API over HTTP, as its own process (uvicorn) on SQLite and on PostgreSQL, with this test
playing the other services on a real Zenoh bus: it hears the specs and cancel requests the API
publishes and answers with the events a planner and a kinematics would send."""

from __future__ import annotations

import functools
import json
import threading
import time

import pytest
import yaml

from services.api.follower import LOST_GRACE
from services.client import wait_for_services
from services.messages import (
    CancelRequest,
    MissionEvent,
    MissionSpec,
    decode,
    load_mission,
    mission_event,
)
from tests.support import sse_client, waits
from tests.support.api_process import ApiProcess
from tests.support.paths import PAPER

pytestmark = pytest.mark.system  # a real API process on a real bus

TOKEN = "s3cret-token"
WAITING = 6
PROBLEM = "application/problem+json"


@pytest.fixture(scope="module", params=["sqlite", "postgresql"])
def api(request, tmp_path_factory):
    if request.param == "sqlite":
        url = f"sqlite:///{tmp_path_factory.mktemp('db') / 'api.db'}"
    else:
        url = request.getfixturevalue("postgres").new_database()
    p = ApiProcess(url, token=TOKEN, FLYALONG_API_MAX_WAITING=str(WAITING),
                   FLYALONG_API_RETRY_AFTER="3", FLYALONG_MAX_STEPS="1000000").start()
    yield p
    p.stop()


@pytest.fixture(scope="module")
def bus(api):
    """The other services, played by this test: a kinematics and a planner that are alive."""
    with api.bus() as b:
        b.token("kinematics", "fake")
        b.token("planner", "fake")
        time.sleep(0.3)
        yield b


@pytest.fixture
def http(api, bus):
    with api.client() as c:
        yield c
        # Whatever a test left waiting ends, so that the next one starts with an empty queue.
        for m in c.get("/missions", params={"limit": 500}).json()["items"]:
            if m["status"] not in ("completed", "failed", "cancelled"):
                say(bus, m["id"], "failed", reason="internal", detail="test cleanup")
        until(lambda: all(m["status"] in ("completed", "failed", "cancelled")
                          for m in c.get("/missions", params={"limit": 500}).json()["items"]))


# The one wait (tests/support/waits.py), with this module's default timeout: a check that raises (the
# API restarting, a page not there yet) is "not yet", and named if it is still the last word.
until = functools.partial(waits.until, timeout=15.0, what="condition", poll=0.05)

def say(bus, mission_id: str, kind: str, service: str = "kinematics/fake", **kw) -> None:
    bus.put(bus.keys.mission(mission_id, "events"), mission_event(mission_id, kind, service, **kw))


def paper(mission_id: str | None = None, **changes) -> dict:
    doc = load_mission(PAPER).model_dump(mode="json", exclude_none=True)
    doc.update(changes)
    if mission_id is None:
        del doc["id"]
    else:
        doc["id"] = mission_id
    return doc


def status(http, mission_id: str) -> str:
    return http.get(f"/missions/{mission_id}").json()["status"]


def test_token_guards_everything_but_health(api, http):
    with api.client(token=None) as anon:
        r = anon.get("/missions")
        assert r.status_code == 401 and r.headers["content-type"] == PROBLEM
        assert r.headers["www-authenticate"].startswith("Bearer")
        assert anon.post("/missions", json=paper("nope")).status_code == 401
        assert anon.get("/metrics").status_code == 401
        assert anon.get("/health").status_code == 200
    with api.client(token="wrong") as bad:
        assert bad.get("/missions").status_code == 401
    assert http.get("/missions").status_code == 200


def test_openapi_and_docs_are_served_without_a_cdn(api):
    with api.client(token=None) as anon:
        spec = anon.get("/openapi.json").json()
        assert {"/missions", "/missions/{mission_id}/events", "/health", "/metrics"} <= set(spec["paths"])
        page = anon.get("/docs")
        assert page.status_code == 200 and "/docs/assets/swagger-ui-bundle.js" in page.text
        assert "cdn" not in page.text.lower()
        js = anon.get("/docs/assets/swagger-ui-bundle.js")
        assert js.status_code == 200 and len(js.content) > 100_000


def test_submit_json_then_yaml_then_preset(http, bus):
    specs = bus.subscribe(bus.keys.all_missions("spec"))
    time.sleep(0.2)
    r = http.post("/missions", json=paper("sub-json"))
    assert r.status_code == 202 and r.headers["location"] == "/missions/sub-json"
    body = r.json()
    assert body["status"] == "submitted" and body["spec"]["id"] == "sub-json"
    assert MissionSpec.model_validate(body["spec"]) == MissionSpec.model_validate(paper("sub-json"))
    heard = until(lambda: specs.get(timeout=0.2), what="the spec on the bus")
    assert decode(MissionSpec, heard.payload).id == "sub-json"

    y = http.post("/missions", content=yaml.safe_dump(paper("sub-yaml")),
                  headers={"Content-Type": "application/yaml"})
    assert y.status_code == 202 and y.json()["id"] == "sub-yaml"
    p = http.post("/missions", json={"preset": "paper-circle", "overrides": {"realtime_factor": 8}})
    assert p.status_code == 202
    assert p.json()["id"].startswith("paper-circle-") and p.json()["spec"]["realtime_factor"] == 8
    n = http.post("/missions", json=paper(None))
    assert n.status_code == 202 and n.json()["id"].startswith("mission-")


def test_idempotency_and_conflicts(http):
    key = {"Idempotency-Key": "k-123"}
    first = http.post("/missions", json={"preset": "paper-circle"}, headers=key)
    again = http.post("/missions", json={"preset": "paper-circle"}, headers=key)
    assert first.status_code == 202 and again.status_code == 200
    assert first.json()["id"] == again.json()["id"]
    other = http.post("/missions", json={"preset": "too-close"}, headers=key)
    assert other.status_code == 422 and other.json()["type"] == "/problems/idempotency-key-reused"
    assert http.post("/missions", json=paper("idem")).status_code == 202
    assert http.post("/missions", json=paper("idem")).status_code == 200  # the same spec again
    clash = http.post("/missions", json=paper("idem", description="another"))
    assert clash.status_code == 409 and clash.headers["content-type"] == PROBLEM
    assert clash.json()["type"] == "/problems/id-conflict"


def test_every_bad_field_is_a_problem(http):
    doc = paper("bad")
    doc["trajectory"][1]["radius"] = 0
    doc["control"]["rate_hz"] = -5
    r = http.post("/missions", json=doc)
    assert r.status_code == 422 and r.headers["content-type"] == PROBLEM
    problem = r.json()
    fields = {e["field"]: e["message"] for e in problem["errors"]}
    assert fields["trajectory[1].circle.radius"] == "Input should be greater than 0"
    assert "control.rate_hz" in fields
    assert "trajectory[1].circle.radius: Input should be greater than 0" in problem["detail"]
    assert problem["status"] == 422 and problem["instance"] == "/missions"

    as_json = {"Content-Type": "application/json"}
    assert http.post("/missions", content=b"{", headers=as_json).status_code == 400
    assert http.post("/missions", content=b"id: x", headers={"Content-Type": "text/plain"}).status_code == 415
    big = http.post("/missions", content=b" " * ((1 << 20) + 1), headers=as_json)
    assert big.status_code == 413 and big.json()["type"] == "/problems/body-too-large"
    huge = http.post("/missions", json=paper("huge", control={"rate_hz": 100_000}, state_rate_hz=100))
    assert huge.status_code == 422 and huge.json()["type"] == "/problems/mission-too-large"
    assert http.get("/missions", params={"limit": 0}).json()["errors"][0]["field"] == "limit"
    assert http.get("/missions", params={"cursor": "garbage"}).status_code == 422
    assert http.get("/missions/none-such").status_code == 404
    assert http.get("/no/such/route").headers["content-type"] == PROBLEM


def test_status_timeline_summary_and_sse_follow_the_bus(http, bus):
    mid = "flown"
    assert http.post("/missions", json=paper(mid)).status_code == 202
    got: list = []
    reader = threading.Thread(
        target=lambda: got.extend(sse_client.collect(http, f"/missions/{mid}/events")[1]))
    reader.start()
    time.sleep(0.3)
    say(bus, mid, "accepted", "planner/fake")
    until(lambda: status(http, mid) == "accepted")
    say(bus, mid, "running", sim_time=0.0)
    say(bus, mid, "planned", "planner/fake")  # overtaken: the status stays running
    until(lambda: status(http, mid) == "running")
    say(bus, mid, "completed", sim_time=85.0, verdict="safe")
    reader.join(timeout=20)
    assert [m.id for m in got] == ["1", "2", "3", "4"]
    assert [m.json()["kind"] for m in got] == ["accepted", "running", "planned", "completed"]
    m = http.get(f"/missions/{mid}").json()
    assert (m["status"], m["verdict"], m["sim_time"]) == ("completed", "safe", 85.0)
    assert [e["seq"] for e in m["events"]] == [1, 2, 3, 4] and m["events"][3]["event"]["kind"] == "completed"

    code, later = sse_client.collect(http, f"/missions/{mid}/events", last_event_id=2)
    assert code == 200 and [x.id for x in later] == ["3", "4"]
    assert sse_client.collect(http, f"/missions/{mid}/events", last_event_id=4)[0] == 204
    assert [x.id for x in sse_client.collect(http, f"/missions/{mid}/events", after=3)[1]] == ["4"]
    assert http.get(f"/missions/{mid}/events", headers={"Last-Event-ID": "x"}).status_code == 422
    assert http.get(f"/missions/{mid}/summary").status_code == 404  # no kinematics sent one


def test_a_mission_flown_again_on_the_bus_is_followed_as_its_new_run(http, bus):
    """`flyalong submit` (or `make up`) of an id that has ended flies it again: the API shows
    that run, not the last one's outcome, and its event stream goes on numbering."""
    mid = "again"
    spec = MissionSpec.model_validate(paper(mid, description="first"))
    bus.put(bus.keys.mission(mid, "spec"), spec)
    until(lambda: status(http, mid) == "submitted")
    say(bus, mid, "accepted", "planner/fake")
    say(bus, mid, "running", sim_time=0.0)
    say(bus, mid, "completed", sim_time=85.0, verdict="safe")
    until(lambda: status(http, mid) == "completed")
    first = http.get(f"/missions/{mid}").json()
    assert (first["origin"], first["verdict"], len(first["events"])) == ("bus", "safe", 3)

    bus.put(bus.keys.mission(mid, "spec"), spec.model_copy(update={"description": "second"}))
    until(lambda: status(http, mid) == "submitted")
    again = http.get(f"/missions/{mid}").json()
    assert again["description"] == "second" and again["created"] > first["created"]
    assert (again["verdict"], again["events"], again["ended"], again["sim_time"]) == (None, [], None, None)
    say(bus, mid, "accepted", "planner/fake")
    say(bus, mid, "running", sim_time=0.0)
    until(lambda: status(http, mid) == "running")
    say(bus, mid, "failed", reason="internal", detail="the second run")
    until(lambda: status(http, mid) == "failed")
    m = http.get(f"/missions/{mid}").json()
    assert [e["seq"] for e in m["events"]] == [4, 5, 6] and m["detail"] == "the second run"
    code, later = sse_client.collect(http, f"/missions/{mid}/events", last_event_id=3)
    assert code == 200 and [(x.id, x.json()["kind"]) for x in later] == [
        ("4", "accepted"), ("5", "running"), ("6", "failed")]
    # The same spec while the mission is not over is no new run.
    bus.put(bus.keys.mission("held", "spec"), MissionSpec.model_validate(paper("held")))
    until(lambda: status(http, "held") == "submitted")
    say(bus, "held", "running", sim_time=0.0)
    until(lambda: status(http, "held") == "running")
    bus.put(bus.keys.mission("held", "spec"), MissionSpec.model_validate(paper("held")))
    time.sleep(0.5)
    assert status(http, "held") == "running"


def test_a_spec_goes_out_again_until_the_planner_answers(http, bus):
    specs = bus.subscribe(bus.keys.mission("unheard", "spec"))
    time.sleep(0.2)
    assert http.post("/missions", json=paper("unheard")).status_code == 202
    until(lambda: specs.queue.qsize() >= 3, timeout=15, what="three publications of the spec")
    say(bus, "unheard", "accepted", "planner/fake")
    until(lambda: status(http, "unheard") == "accepted")
    time.sleep(0.5)
    n = specs.queue.qsize()
    time.sleep(3)
    assert specs.queue.qsize() == n


def test_cancel(http, bus):
    cancels = bus.subscribe(bus.keys.mission("flying", "cancel"))
    time.sleep(0.2)
    # Nobody took it yet: the API ends it at once.
    assert http.post("/missions", json=paper("early")).status_code == 202
    r = http.post("/missions/early/cancel")
    assert r.status_code == 202 and r.json()["status"] == "cancelled"
    assert http.post("/missions/early/cancel").status_code == 200
    # Flying: a cancel request on the bus, sent again until the kinematics ends it.
    assert http.post("/missions", json=paper("flying")).status_code == 202
    say(bus, "flying", "accepted", "planner/fake")
    say(bus, "flying", "running", sim_time=0.0)
    until(lambda: status(http, "flying") == "running")
    t0 = time.time()
    r = http.post("/missions/flying/cancel")
    assert r.status_code == 202 and r.json()["cancel_requested"] is not None
    first = decode(CancelRequest, until(lambda: cancels.get(timeout=0.2)).payload)
    assert first.mission_id == "flying" and first.requested_by.startswith("api/")
    assert first.wall_time >= t0 - 1
    until(lambda: cancels.get(timeout=0.2), timeout=10, what="the cancel request sent again")
    say(bus, "flying", "cancelled", reason="cancelled", sim_time=3.2, verdict="unchecked")
    until(lambda: status(http, "flying") == "cancelled")
    done = http.post("/missions", json=paper("done"))
    assert done.status_code == 202
    say(bus, "done", "completed", sim_time=85.0, verdict="safe")
    until(lambda: status(http, "done") == "completed")
    assert http.post("/missions/done/cancel").status_code == 409
    assert http.post("/missions/none-such/cancel").status_code == 404


def test_too_many_waiting_missions_get_429(http):
    codes = [http.post("/missions", json={"preset": "paper-circle"}) for _ in range(WAITING + 2)]
    assert [c.status_code for c in codes].count(202) == WAITING
    refused = [c for c in codes if c.status_code == 429]
    assert len(refused) == 2 and refused[0].headers["retry-after"] == "3"
    assert refused[0].json()["type"] == "/problems/too-many-missions"


def test_listing_pages_and_filters(http, bus):
    ids = [http.post("/missions", json={"preset": "too-close"}).json()["id"] for _ in range(5)]
    for mid in ids[:2]:
        say(bus, mid, "failed", "planner/fake", reason="unreachable", verdict="unchecked")
    until(lambda: all(status(http, m) == "failed" for m in ids[:2]))
    pages, url = [], "/missions?limit=2"
    while url:
        page = http.get(url).json()
        pages.append([m["id"] for m in page["items"]])
        url = page["next"]
    listed = [i for p in pages for i in p]
    assert len(listed) == len(set(listed)) and all(len(p) <= 2 for p in pages)
    assert listed.index(ids[4]) < listed.index(ids[0])  # newest first
    failed = http.get("/missions", params={"status": "failed", "verdict": "unchecked", "limit": 500}).json()
    assert set(ids[:2]) <= {m["id"] for m in failed["items"]}
    assert http.get("/missions", params={"robot": "nobody"}).json()["items"] == []
    assert http.get("/missions", params={"status": "flying"}).status_code == 422


def test_delete(http, bus):
    assert http.post("/missions", json=paper("gone")).status_code == 202
    assert http.delete("/missions/gone").status_code == 409  # not finished
    say(bus, "gone", "failed", "planner/fake", reason="unreachable")
    until(lambda: status(http, "gone") == "failed")
    assert http.delete("/missions/gone").status_code == 204
    assert http.get("/missions/gone").status_code == 404


def test_live_states_for_dashboards(http, bus):
    assert http.post("/missions", json=paper("live")).status_code == 202
    say(bus, "live", "running", sim_time=0.0)
    until(lambda: status(http, "live") == "running")
    stop = threading.Event()

    def publish() -> None:
        n = 0
        while not stop.is_set():
            # Any payload does for the thinning: the API forwards the bytes it got.
            bus.put(bus.keys.mission("live", "state"), json.dumps({"mission_id": "live", "seq": n}).encode())
            n += 1
            time.sleep(0.01)

    t = threading.Thread(target=publish)
    t.start()
    try:
        start = time.monotonic()
        with http.stream("GET", "/missions/live/events", params={"states": 5}) as r:
            got = [m for m in sse_client.read(r, limit=12)]
        took = time.monotonic() - start
    finally:
        stop.set()
        t.join()
    states = [m for m in got if m.event == "state"]
    assert len(states) >= 9 and all(m.id is None for m in states)
    seqs = [m.json()["seq"] for m in states]
    assert seqs == sorted(seqs) and seqs[-1] - seqs[0] >= 8 * 10  # thinned, ~20 published per one
    assert took >= 1.6  # at most 5 a second


def test_restart_follows_live_missions_and_fails_orphans(api, http, bus):
    assert http.post("/missions", json=paper("survivor")).status_code == 202
    assert http.post("/missions", json=paper("orphan")).status_code == 202
    say(bus, "survivor", "running", sim_time=0.0)  # held by kinematics/fake, alive
    say(bus, "orphan", "running", "kinematics/dead", sim_time=1.0)  # held by no live instance
    until(lambda: status(http, "survivor") == "running" and status(http, "orphan") == "running")
    _, before = sse_client.collect(http, "/missions/survivor/events", limit=1)
    api.kill()
    api.start()
    with api.client() as again:
        until(lambda: status(again, "orphan") == "failed", timeout=20)
        orphan = again.get("/missions/orphan").json()
        assert orphan["reason"] == "service-lost" and "kinematics/dead" in orphan["detail"]
        assert status(again, "survivor") == "running"
        say(bus, "survivor", "completed", sim_time=85.0, verdict="safe")
        until(lambda: status(again, "survivor") == "completed")
        _, after = sse_client.collect(again, "/missions/survivor/events", last_event_id=int(before[0].id))
        assert [m.json()["kind"] for m in before + after] == ["running", "completed"]


def test_a_mission_flown_again_after_a_restart_is_its_next_run(api, http, bus):
    """`make up` stopped mid-flight, then `make up` again: the database still has the mission
    running on a kinematics that is gone when the spec comes again. That run ends lost in the
    database only; nothing on the bus stops the new flight of the same id."""
    assert http.post("/missions", json=paper("reflown")).status_code == 202
    say(bus, "reflown", "running", "kinematics/stopped", sim_time=3.0)
    until(lambda: status(http, "reflown") == "running")
    heard = bus.subscribe(bus.keys.mission("reflown", "events"))
    before = set(wait_for_services(bus, ("api",))["api"])
    api.kill()
    api.start()
    # As `flyalong up --submit` does: the spec goes out once the (new) API is on the bus.
    until(lambda: set(wait_for_services(bus, ("api",), timeout=1.0)["api"]) - before)
    bus.put(bus.keys.mission("reflown", "spec"), MissionSpec.model_validate(paper("reflown")))
    with api.client() as again:
        until(lambda: status(again, "reflown") == "submitted")
        say(bus, "reflown", "accepted", "planner/fake")
        say(bus, "reflown", "running", sim_time=0.0)
        until(lambda: status(again, "reflown") == "running")
        time.sleep(LOST_GRACE + 2.0)  # past the grace a lost holder has after a restart
        assert status(again, "reflown") == "running"
        said = []
        while (item := heard.get(timeout=0.05)) is not None:
            said.append(decode(MissionEvent, item.payload))
        assert [(e.kind, e.service) for e in said] == [("accepted", "planner/fake"),
                                                      ("running", "kinematics/fake")]
        say(bus, "reflown", "completed", sim_time=85.0, verdict="safe")
        until(lambda: status(again, "reflown") == "completed")
        _, events = sse_client.collect(again, "/missions/reflown/events", limit=3)
        assert [m.json()["kind"] for m in events] == ["accepted", "running", "completed"]


def test_a_kept_alive_connection_outlives_a_client_s_pause(api):
    """A client that pauses between two requests (it verifies a download, say) reuses its
    connection: the API does not close it after uvicorn's 5 s, when a request on its way would
    meet a reset (services.api.service.KEEP_ALIVE)."""
    import http.client
    import socket

    host, port = api.url.removeprefix("http://").split(":")
    conn = http.client.HTTPConnection(host, int(port), timeout=10)
    try:
        conn.request("GET", "/health")
        first = conn.getresponse()
        first.read()
        assert first.status in (200, 503) and not first.will_close
        sock = conn.sock
        time.sleep(6.0)
        sock.setblocking(False)
        try:
            closed = sock.recv(1, socket.MSG_PEEK) == b""
        except BlockingIOError:
            closed = False  # nothing to read and not closed: still open
        sock.setblocking(True)
        assert not closed, "the API closed the idle connection"
        conn.request("GET", "/health")
        second = conn.getresponse()
        second.read()
        assert conn.sock is sock and second.status == first.status  # the same connection
    finally:
        conn.close()
