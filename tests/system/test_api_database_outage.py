"""The API's database down in the middle of the work: requests answer 503 problem+json (nothing
acknowledged that was not stored), the bus's events that came meanwhile are stored once it is
back, and the API answers again without a restart. A PostgreSQL server of this test's own, which
it stops and starts; the API a real process."""

from __future__ import annotations

import functools

import pytest

from services.messages import load_mission, mission_event
from tests.support import waits
from tests.support.api_process import ApiProcess
from tests.support.paths import PAPER
from tests.support.postgres import PostgresServer

pytestmark = pytest.mark.system  # a PostgreSQL server and an API process

until = functools.partial(waits.until, timeout=30.0, poll=0.1)


def paper(mission_id: str) -> dict:
    doc = load_mission(PAPER).model_dump(mode="json", exclude_none=True)
    doc["id"] = mission_id
    return doc


@pytest.fixture
def database():
    server = PostgresServer().start()
    try:
        yield server
    finally:
        server.stop()


def test_the_database_down_is_503_and_nothing_is_lost(database):
    api = ApiProcess(database.new_database()).start()
    try:
        with api.client() as http, api.bus() as bus:
            bus.token("planner", "fake")
            assert http.post("/missions", json=paper("before")).status_code == 202
            database.pause()
            r = http.post("/missions", json=paper("during"))
            assert r.status_code == 503 and r.headers["content-type"] == "application/problem+json"
            assert r.json()["type"] == "/problems/database-unavailable" and r.headers["retry-after"]
            for path in ("/missions", "/missions/before", "/health"):
                got = http.get(path)
                assert got.status_code == 503, (path, got.status_code, got.text[:200])
                assert got.headers["content-type"] == "application/problem+json"
            # The bus goes on meanwhile: what it says of a mission must not be lost.
            for kind in ("accepted", "planned"):
                bus.put(bus.keys.mission("before", "events"),
                        mission_event("before", kind, "planner/fake"))
            database.resume()
            until(lambda: http.get("/health").status_code == 200, what="the API answering again")
            kinds = until(lambda: (k := [e["event"]["kind"] for e in
                                         http.get("/missions/before").json()["events"]])
                          and "planned" in k and k, what="the events heard while it was down")
            assert kinds[:2] == ["accepted", "planned"] and kinds.count("accepted") == 1
            assert http.get("/missions/before").json()["status"] == "planned"
            # The refused submission was not acknowledged, so it is not there; sent again, it is.
            assert http.get("/missions/during").status_code == 404
            assert http.post("/missions", json=paper("during")).status_code == 202
        log = "".join(api.output)
        assert "the database is unavailable" in log and "nothing was lost" in log
        assert "Traceback" not in log, log[-3000:]
    finally:
        api.stop()
