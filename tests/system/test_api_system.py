"""The mission service end to end: `flyalong up` (every service its own process, the API
among them) on SQLite and on a real PostgreSQL, driven over HTTP as a script or a dashboard
would. Nothing is mocked."""

from __future__ import annotations

import functools
import os
import signal
import threading
import time

import httpx
import pytest

from services.messages import CancelRequest, MissionEvent, MissionSummary, decode, load_mission
from services.recorder.reading import read_all, verify
from tests.support import sse_client, waits
from tests.support.missions import short_paper
from tests.support.paths import PAPER
from tests.support.system import System

pytestmark = pytest.mark.system  # `flyalong up` with the API

TERMINAL = ("completed", "failed", "cancelled")


@pytest.fixture(scope="module", params=["sqlite", "postgresql"])
def system(request, tmp_path_factory):
    env = {"FLYALONG_API_MAX_WAITING": "8", "FLYALONG_API_RETRY_AFTER": "1"}
    if request.param == "postgresql":
        env["FLYALONG_DATABASE_URL"] = request.getfixturevalue("postgres").new_database()
    s = System(prefix=f"api-sys-{request.param}", **env)
    s.start(timeout=120)
    yield s
    s.stop()



def short(rtf: float, **changes) -> dict:
    doc = short_paper(load_mission(PAPER)).model_dump(mode="json", exclude_none=True)
    doc["realtime_factor"] = "Infinity" if rtf == float("inf") else rtf  # JSON has no inf
    del doc["id"]
    doc.update(changes)
    return doc


def light(description: str) -> dict:
    """A short mission, flat out, with few states (the collision check of each costs)."""
    return short(float("inf"), description=description, state_rate_hz=10.0)


# The one wait (tests/support/waits.py), with this module's default timeout: a check that raises (the
# API restarting, a page not there yet) is "not yet", and named if it is still the last word.
until = functools.partial(waits.until, timeout=60.0, what="condition", poll=0.1)

def follow(http, mission_id: str, timeout: float = 120.0) -> list[sse_client.Message]:
    code, messages = sse_client.collect(http, f"/missions/{mission_id}/events", timeout=timeout)
    assert code == 200
    return messages


def follow_after(http, mission_id: str, last: int) -> list[sse_client.Message]:
    code, messages = sse_client.collect(http, f"/missions/{mission_id}/events", last_event_id=last)
    assert code == 200
    return messages


def finished_recording(http, mission_id: str) -> httpx.Response:
    """The recording, once the recorder has finished it (409 not-finished before)."""
    return until(lambda: (r := http.head(f"/missions/{mission_id}/recording")).status_code == 200
                 and r.headers["cache-control"] == "no-cache" and r, timeout=60,
                 what="the finished recording")


def test_up_prints_the_api(system):
    assert f"api: {system.api_url}" in system.read_output()
    health = httpx.get(f"{system.api_url}/health").json()
    assert health["status"] == "ok" and health["missing"] == []
    assert set(health["services"]) >= {"planner", "kinematics", "collision", "recorder", "api"}


def test_paper_mission_through_the_api(system, http, tmp_path):
    r = http.post("/missions", json={"preset": "paper-circle", "overrides": {"realtime_factor": "Infinity"}})
    assert r.status_code == 202
    mid = r.json()["id"]
    events = follow(http, mid)
    assert [m.id for m in events] == [str(i) for i in range(1, len(events) + 1)]
    kinds = [m.json()["kind"] for m in events]
    # The stream goes on past the end to the recorder's word that the files are closed: from
    # that moment they are served whole, not 409.
    assert [k for k in kinds if k in TERMINAL] == ["completed"] and kinds[-1] == "artifacts-ready"
    assert events[-1].json()["service"].startswith("recorder/")
    assert http.head(f"/missions/{mid}/recording").status_code == 200
    m = http.get(f"/missions/{mid}").json()
    assert {"recording", "states.csv"} <= set(m["artifacts"])
    assert m["status"] == "completed" and m["verdict"] == "safe"
    summary = MissionSummary.model_validate(m["summary"])
    assert summary.circles[0].base_rotation_deg == pytest.approx(1.755, abs=5e-4)
    assert summary.states == 8501
    assert http.get(f"/missions/{mid}/summary").json() == m["summary"]

    head = finished_recording(http, mid)
    size = int(head.headers["content-length"])
    whole = http.get(f"/missions/{mid}/recording")
    assert whole.status_code == 200 and len(whole.content) == size
    path = tmp_path / "paper.mcap"
    path.write_bytes(whole.content)
    messages, info = read_all(path)
    assert info.footer and verify(path) == len(messages)
    assert sum(1 for x in messages if x.topic.endswith(f"/{mid}/state")) == 8501
    part = http.get(f"/missions/{mid}/recording", headers={"Range": "bytes=100-1099"})
    assert part.status_code == 206 and part.content == whole.content[100:1100]
    assert part.headers["content-range"] == f"bytes 100-1099/{size}"
    assert http.get(f"/missions/{mid}/recording", headers={"Range": f"bytes={size + 10}-"}).status_code == 416
    csv = http.get(f"/missions/{mid}/states.csv")
    assert csv.status_code == 200 and csv.text.startswith("t,base_x") and csv.text.count("\n") == 8502
    assert http.get(f"/missions/{mid}/plots/nonsense.png").status_code == 422
    if "FLYALONG_DATABASE_URL" not in system.env:  # plots do not depend on the database: once
        png = http.get(f"/missions/{mid}/plots/base_drift.png")
        assert png.status_code == 200 and png.content[:8] == b"\x89PNG\r\n\x1a\n"
        assert set(http.get(f"/missions/{mid}").json()["artifacts"]) >= {"recording", "states.csv",
                                                                         "base_drift.png"}


def get_through_resets(http, url: str, resets: list[str]) -> httpx.Response:
    """GET, again on a new connection while the API resets it. Full runs of the suite saw
    `Connection reset by peer` here in the PostgreSQL half, at the 6th to 8th mission, never in
    the module alone: not understood yet, so each one is counted and printed with what
    `flyalong up` said about the API, and the files' contract below is still asserted."""
    for _ in range(150):
        try:
            return http.get(url)
        except httpx.TransportError as err:
            resets.append(f"{url}: {err!r}")
            time.sleep(0.2)
    raise AssertionError(f"{url}: no answer through {len(resets)} resets")


def test_files_are_served_whole_from_the_first_instant_completed_is_seen(system, http, tmp_path):
    """The README's `curl .../recording` as soon as the mission reads `completed`, ten times:
    each answer is 409 not-finished (with Retry-After, the file not among the artifacts) or the
    whole file; never a partial file with a 200."""
    resets: list[str] = []
    for i in range(10):
        r = http.post("/missions", json={"preset": "paper-circle",
                                         "overrides": {"realtime_factor": "Infinity"}})
        assert r.status_code == 202
        mid = r.json()["id"]
        until(lambda mid=mid: http.get(f"/missions/{mid}").json()["status"] in TERMINAL, timeout=120,
              poll=0.02, what=f"mission {i} ended")
        m = http.get(f"/missions/{mid}").json()
        assert m["status"] == "completed", m
        early = 0
        while True:  # each file, asked for at once: 409 until it is closed, then whole
            answers = {name: get_through_resets(http, f"/missions/{mid}/{name}", resets)
                       for name in ("recording", "states.csv")}
            refused = [name for name, r in answers.items() if r.status_code == 409]
            for name in refused:
                r = answers[name]
                assert r.headers["content-type"] == "application/problem+json"
                assert r.json()["type"] == "/problems/not-finished" and r.headers["retry-after"]
            if not refused:
                break
            early += 1
            assert early < 200, "the recording was never finished"
            time.sleep(0.05)
        rec, csv = answers["recording"], answers["states.csv"]
        assert rec.status_code == 200 and csv.status_code == 200, (rec.text[:300], csv.text[:300])
        path = tmp_path / f"{i}.mcap"
        path.write_bytes(rec.content)
        messages, info = read_all(path)
        assert info.footer and verify(path) == len(messages), f"mission {i}: not whole"
        assert sum(1 for x in messages if x.topic.endswith(f"/{mid}/state")) == 8501
        assert csv.text.count("\n") == 8502, f"mission {i}: the text log is not whole"
        assert set(http.get(f"/missions/{mid}").json()["artifacts"]) >= {"recording", "states.csv"}
        print(f"mission {i}: {early} x 409 before the whole file ({len(rec.content)} bytes)")
    if resets:
        api_lines = [line for line in system.read_output().splitlines() if "api" in line]
        print(f"{len(resets)} connection resets: {resets[:3]}; flyalong up on the API: "
              f"{api_lines[-5:]}")


def test_a_robot_uploaded_through_the_api_flies_on_the_bus(system, http):
    """POST /robots registers a model for every service of this host; a mission naming it flies
    as the same mission on the chaser does (a copy under another name), and a path still does
    not get through."""
    import base64

    chaser = PAPER.parents[1] / "chaser"
    body = {"name": "chaser-twin", "urdf": (chaser / "chaser.urdf").read_text(),
            "srdf": (chaser / "chaser.srdf").read_text(),
            "files": {f"meshes/{p.name}": base64.b64encode(p.read_bytes()).decode()
                      for p in (chaser / "meshes").iterdir()}}
    r = http.post("/robots", json=body)
    assert r.status_code == 201, r.text
    assert r.headers["location"] == "/robots/chaser-twin" and r.json()["dof"] == 6
    assert "chaser-twin" in [x["name"] for x in http.get("/robots").json()]
    again = http.post("/robots", json=body)
    assert again.status_code == 409 and again.json()["type"] == "/problems/robot-exists"
    bad = http.post("/robots", json={**body, "name": "evil", "files": {"../x.glb": "eA=="}})
    assert bad.status_code == 422 and bad.json()["errors"][0]["field"] == "files.../x.glb"

    ends = {}
    for robot in ("chaser", "chaser-twin"):
        mid = http.post("/missions", json=light(f"on {robot}") | {"robot": robot}).json()["id"]
        follow(http, mid)
        ends[robot] = http.get(f"/missions/{mid}").json()
    twin, original = ends["chaser-twin"], ends["chaser"]
    assert (twin["status"], twin["verdict"]) == ("completed", "safe") == (original["status"],
                                                                           original["verdict"])
    assert twin["summary"]["states"] == original["summary"]["states"]
    assert twin["summary"]["base_rotation_deg"] == original["summary"]["base_rotation_deg"]
    path = http.post("/missions", json=light("a path") | {"robot": str(chaser / "chaser.urdf")})
    mid = path.json()["id"]
    follow(http, mid)
    failed = http.get(f"/missions/{mid}").json()
    assert failed["status"] == "failed" and "not a path" in failed["detail"], failed


def test_kill_9_of_the_api_mid_mission(system, http):
    with system.bus() as bus:
        heard = bus.subscribe(bus.keys.all_missions("events"))
        time.sleep(0.3)
        r = http.post("/missions", json=short(6.0))  # ~4 s of wall time: it ends while the API is down
        mid = r.json()["id"]
        seen: list[sse_client.Message] = []
        with http.stream("GET", f"/missions/{mid}/events") as stream:
            for message in sse_client.read(stream):
                seen.append(message)
                if message.json()["kind"] == "running":
                    break
        api_pid = system.pids()["api"]
        os.kill(api_pid, signal.SIGKILL)
        # `flyalong up` restarts it; it takes in what it missed from the recording.
        until(lambda: _answers(system.api_url), timeout=60, what="the API back")
        until(lambda: http.get(f"/missions/{mid}").json()["status"] in TERMINAL, timeout=60,
              what="the mission's end")
        listed = [m["id"] for m in http.get("/missions", params={"limit": 500}).json()["items"]]
        assert mid in listed
        last = http.get(f"/missions/{mid}").json()["events"][-1]["seq"]
        rest = follow_after(http, mid, int(seen[-1].id)) if int(seen[-1].id) < last else []
        on_bus = []
        while (item := heard.get(timeout=1.0)) is not None:
            e = decode(MissionEvent, item.payload)
            if e.mission_id == mid:
                on_bus.append(e)
    got = seen + rest
    assert [int(m.id) for m in got] == list(range(1, len(got) + 1))  # each exactly once, in order
    assert sorted(MissionEvent.model_validate(m.json()).model_dump_json() for m in got) == \
        sorted(e.model_dump_json() for e in on_bus)
    m = http.get(f"/missions/{mid}").json()
    assert m["status"] == "completed" and m["summary"] is not None
    assert "api" in system.read_output() and f"(pid {api_pid}) exited" in system.read_output()


def _answers(url: str) -> bool:
    try:
        return httpx.get(f"{url}/health", timeout=2).status_code == 200
    except httpx.HTTPError:
        return False


def test_twenty_concurrent_posts(system, http):
    results: dict[int, httpx.Response] = {}
    key = f"burst-{time.time_ns()}"

    def burst(description: str) -> dict:
        # ~2.5 s each: the kinematics' four slots stay busy while the burst comes, so missions
        # wait (flat out, a mission is over before the next post).
        return short(10.0, description=description, state_rate_hz=10.0)

    def post(i: int) -> None:
        with httpx.Client(base_url=system.api_url, timeout=60) as c:
            results[i] = c.post("/missions", json=burst(f"{key}-{i}"),
                                headers={"Idempotency-Key": f"{key}-{i}"})

    threads = [threading.Thread(target=post, args=(i,)) for i in range(20)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert all(r.status_code in (202, 429) for r in results.values())
    refused = [i for i, r in results.items() if r.status_code == 429]
    assert all(int(results[i].headers["retry-after"]) >= 1 for i in refused)
    assert 0 < len(refused) < 20  # the bound of 8 waiting missions held some back
    # The refused retry as told, with the same key: nothing is lost or made twice.
    for i in refused:
        while results[i].status_code == 429:
            time.sleep(int(results[i].headers["retry-after"]))
            results[i] = http.post("/missions", json=burst(f"{key}-{i}"),
                                   headers={"Idempotency-Key": f"{key}-{i}"})
        assert results[i].status_code == 202
    ids = {r.json()["id"] for r in results.values()}
    assert len(ids) == 20
    until(lambda: all(http.get(f"/missions/{i}").json()["status"] in TERMINAL for i in ids),
          timeout=180, what="20 missions' ends")
    mine = [m for m in http.get("/missions", params={"limit": 500}).json()["items"]
            if m["description"].startswith(key)]
    assert sorted(m["id"] for m in mine) == sorted(ids)
    assert {m["status"] for m in mine} == {"completed"}
    for i in ids:
        kinds = [e["event"]["kind"] for e in http.get(f"/missions/{i}").json()["events"]]
        assert kinds.count("completed") == 1


def test_cancel_stops_a_flying_mission_within_half_a_second(system, http, tmp_path):
    with system.bus() as bus:
        cancels = bus.subscribe(bus.keys.all_missions("cancel"))
        mid = http.post("/missions", json=short(1.0)).json()["id"]
        with http.stream("GET", f"/missions/{mid}/events") as stream:
            for message in sse_client.read(stream):
                if message.json()["kind"] == "running":
                    break
        time.sleep(1.0)
        r = http.post(f"/missions/{mid}/cancel")
        assert r.status_code == 202
        request = decode(CancelRequest, until(lambda: cancels.get(timeout=0.2)).payload)
        events = follow(http, mid)
    end = next(e for e in (MissionEvent.model_validate(m.json()) for m in reversed(events))
               if e.kind in TERMINAL)
    assert end.kind == "cancelled" and end.wall_time - request.wall_time <= 0.5
    m = http.get(f"/missions/{mid}").json()
    assert m["status"] == "cancelled" and m["reason"] == "cancelled"
    assert http.post(f"/missions/{mid}/cancel").status_code == 200
    finished_recording(http, mid)
    path = tmp_path / "cancelled.mcap"
    path.write_bytes(http.get(f"/missions/{mid}/recording").content)
    assert verify(path) > 0
    assert http.delete(f"/missions/{mid}").status_code == 204
    assert http.get(f"/missions/{mid}/recording").status_code == 404
    assert not list(system.recordings.glob(f"{mid}-*"))
