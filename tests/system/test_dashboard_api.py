"""What the API adds for the dashboard, over HTTP, with the API as its own process and this test
playing the other services on a real Zenoh bus: the feed of every mission's changes (/events),
clearances beside the states in a mission's stream, key numbers in every listing, search by
id, a recording's time series, the recordings and their playback, /system, the page at `/`
and the token from a cookie (an EventSource cannot send a header)."""

from __future__ import annotations

import datetime as dt
import threading

import httpx
import pytest

from services.messages import (
    Clearance,
    MissionSpec,
    MissionSummary,
    PairDistance,
    load_mission,
    mission_event,
)
from tests.support import sse_client
from tests.support.api_process import ApiProcess
from tests.support.missions import short_paper
from tests.support.paths import PAPER
from tests.support.viewer import mission_messages, write_mcap
from tests.support.waits import linked, until

pytestmark = pytest.mark.system  # a real API process on a real bus

TOKEN = "dash-token"


@pytest.fixture(scope="module")
def api(tmp_path_factory):
    p = ApiProcess(f"sqlite:///{tmp_path_factory.mktemp('db') / 'api.db'}", token=TOKEN).start()
    yield p
    p.stop()


@pytest.fixture(scope="module")
def bus(api):
    with api.bus() as b:  # a planner and a kinematics, played by this test
        b.token("kinematics", "fake")
        b.token("planner", "fake")
        linked(b, ["api"])  # what this session publishes from now on reaches the API
        with api.client() as c:
            until(lambda: {"planner", "kinematics"} <= set(c.get("/health").json()["services"]), 15,
                  "the API to see the planner and the kinematics")
        yield b


@pytest.fixture
def http(api, bus):
    with api.client() as c:
        yield c


def say(bus, mission_id: str, kind: str, **kw) -> None:
    bus.put(bus.keys.mission(mission_id, "events"), mission_event(mission_id, kind, "kinematics/fake", **kw))


def spec_doc(mission_id: str, **changes) -> dict:
    doc = load_mission(PAPER).model_dump(mode="json", exclude_none=True)
    doc.update(id=mission_id, **changes)
    return doc


class Feed:
    """/events read on a thread, as the missions table reads it."""

    def __init__(self, api: ApiProcess) -> None:
        self.messages: list[sse_client.Message] = []
        self.open = threading.Event()
        self.stop = False
        self.thread = threading.Thread(target=self._read, args=(api,), daemon=True)
        self.thread.start()
        assert self.open.wait(10), "the feed did not open"

    def _read(self, api: ApiProcess) -> None:
        try:
            with api.client() as c, c.stream("GET", "/events", timeout=httpx.Timeout(60, read=60)) as r:
                if r.status_code == 200:
                    self.open.set()
                for m in sse_client.read(r):
                    self.messages.append(m)
                    if self.stop:
                        return
        except httpx.HTTPError:
            return  # the API stopped at the end of the module

    def seen(self, event: str, **match) -> list[dict]:
        out = []
        for m in list(self.messages):
            if m.event == event:
                doc = m.json()
                if all(doc.get(k) == v for k, v in match.items()):
                    out.append(doc)
        return out


def test_the_feed_tells_every_change_of_every_mission(api, http, bus):
    feed = Feed(api)
    r = http.post("/missions", json=spec_doc("feed-one"))
    assert r.status_code == 202
    until(lambda: feed.seen("mission", id="feed-one", status="submitted"), 15, "the new mission in the feed")
    say(bus, "feed-one", "accepted")
    say(bus, "feed-one", "running", sim_time=0.0)
    until(lambda: feed.seen("mission", id="feed-one", status="running"), 15, "running in the feed")
    say(bus, "feed-one", "completed", sim_time=85.0, verdict="safe")
    done = until(lambda: feed.seen("mission", id="feed-one", status="completed"), 15, "completed")[-1]
    assert done["verdict"] == "safe" and done["numbers"]["planned_duration"] == 85.0
    # A spec another client publishes on the bus is listed too.
    bus.put(bus.keys.mission("from-the-bus", "spec"), MissionSpec.model_validate(spec_doc("from-the-bus")))
    until(lambda: feed.seen("mission", id="from-the-bus"), 15, "the bus's mission in the feed")
    assert http.delete("/missions/feed-one").status_code == 204
    until(lambda: feed.seen("deleted", id="feed-one"), 15, "the deletion in the feed")
    feed.stop = True


def test_a_listing_carries_the_key_numbers_and_finds_by_part_of_the_id(http, bus):
    for mid in ("numbers-alpha", "numbers-beta", "other-gamma"):
        assert http.post("/missions", json=spec_doc(mid)).status_code == 202
    summary = {
        "mission_id": "numbers-alpha", "status": "completed", "verdict": "safe", "duration": 85.0,
        "steps": 85000, "states": 8501, "max_err_pos": 1.5e-7, "max_err_rot_deg": 1.8e-6,
        "base_translation": 0.0165, "base_rotation_deg": 10.738, "base_rpy_change_deg": [1.0, 2.0, 3.0],
        "circles": [{"t_start": 20.0, "t_end": 80.0, "ee_return_error": 7e-14, "base_translation": 4.6e-4,
                     "base_rotation_deg": 1.755, "base_rpy_change_deg": [-0.66, -1.27, -1.01]}],
        "joint_ranges": [], "max_momentum": 3.5e-15, "max_com_drift": 1.6e-14, "min_sigma": 0.17,
        "rate_limited_steps": 0, "wall_time": 40.0, "steps_per_second": 2125.0,
        "collision": {"verdict": "safe", "safety_clearance": 0.05, "min_distance": 0.0714}}
    say(bus, "numbers-alpha", "completed", sim_time=85.0, verdict="safe")
    bus.put(bus.keys.mission("numbers-alpha", "summary"), MissionSummary.model_validate(summary))
    until(lambda: http.get("/missions/numbers-alpha").json()["summary"] is not None, 15, "the summary")
    page = http.get("/missions", params={"q": "numbers"}).json()
    assert {m["id"] for m in page["items"]} == {"numbers-alpha", "numbers-beta"}
    n = next(m for m in page["items"] if m["id"] == "numbers-alpha")["numbers"]
    assert n["circle_base_rotation_deg"] == 1.755 and n["base_rotation_deg"] == 10.738
    assert n["min_clearance"] == 0.0714 and n["safety_clearance"] == 0.05
    assert n["max_err_pos"] == 1.5e-7 and n["duration"] == 85.0 and n["planned_duration"] == 85.0
    beta = next(m for m in page["items"] if m["id"] == "numbers-beta")["numbers"]
    assert beta["duration"] is None and beta["min_clearance"] is None  # not known yet
    # Paging keeps the search; a search with % or _ is a plain substring.
    first = http.get("/missions", params={"q": "numbers", "limit": 1}).json()
    assert "q=numbers" in first["next"]
    assert http.get("/missions", params={"q": "%"}).json()["items"] == []
    assert http.get("/missions/numbers-alpha").json()["numbers"]["circle_base_rotation_deg"] == 1.755


@pytest.fixture(scope="module")
def short_messages(paper_spec):
    """The short paper mission's messages, simulated once."""
    short = short_paper(paper_spec)
    return short, mission_messages(short)


def renamed(message, mission_id: str):
    field = "id" if isinstance(message, MissionSpec) else "mission_id"
    return message.model_copy(update={field: mission_id}) if hasattr(message, field) else message


def test_the_mission_stream_carries_clearances_beside_the_states(api, http, bus, short_messages):
    short = short_messages[0].model_copy(update={"id": "with-clearance"})
    assert http.post("/missions", json=short.model_dump(mode="json", exclude_none=True)).status_code == 202
    say(bus, short.id, "running", sim_time=0.0)
    states = [renamed(m, short.id) for t, m in short_messages[1] if t == "state"]
    got: list[sse_client.Message] = []

    def read() -> None:
        with api.client() as c, c.stream("GET", f"/missions/{short.id}/events", params={"states": 20},
                                         timeout=httpx.Timeout(30, read=30)) as r:
            got.extend(sse_client.read(r))  # until the stream ends, at the terminal event

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    until(lambda: any(m.event == "message" and m.json()["kind"] == "running" for m in list(got)), 15,
          "the stream to be open (its first event)")
    pair = PairDistance(a="end_detector", b="target/bus", distance=0.08, point_a=[0, 0, 0],
                        point_b=[0, 0, 0.08])

    def kinds() -> set[str]:
        return {m.event for m in list(got)}

    # A state and its clearance at a time, until the stream has carried both (it thins them).
    for s in states:
        bus.put(bus.keys.mission(short.id, "state"), s)
        bus.put(bus.keys.mission(short.id, "clearance"), Clearance(
            mission_id=short.id, seq=s.seq, t=s.t, min_distance=0.08 - s.t * 1e-3, closest=pair,
            in_collision=False, below_margin=False, closest_pairs=[pair]))
        try:
            until(lambda: {"state", "clearance"} <= kinds(), 0.06, "a state and a clearance")
            break
        except AssertionError:
            continue
    say(bus, short.id, "completed", sim_time=states[-1].t, verdict="safe")
    reader.join(timeout=30)
    assert {"state", "clearance"} <= kinds(), kinds()
    c = next(m.json() for m in got if m.event == "clearance")
    assert c["mission_id"] == short.id and 0.05 < c["min_distance"] <= 0.08
    state = next(m.json() for m in got if m.event == "state")
    assert state["mission_id"] == short.id and len(state["q"]) == 6
    assert got[-1].json()["kind"] == "completed"


def test_series_recordings_and_playback_of_a_recording(api, http, bus, short_messages):
    short = short_messages[0].model_copy(update={"id": "recorded-one"})
    assert http.post("/missions", json=short.model_dump(mode="json", exclude_none=True)).status_code == 202
    assert http.get("/missions/recorded-one/series").status_code == 404  # no recording yet
    messages = [(t, renamed(m, short.id)) for t, m in short_messages[1]]
    api.recordings.mkdir(parents=True, exist_ok=True)
    stamp = dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    write_mcap(api.recordings / f"recorded-one-{stamp}.mcap", short.id, messages, prefix=api.prefix)
    series = http.get("/missions/recorded-one/series", params={"points": 100}).json()
    states = [m for t, m in messages if t == "state"]
    assert series["finished"] and series["states_total"] == len(states)
    assert series["plan_duration"] == pytest.approx(24.5)
    s = series["states"]
    assert len(s["t"]) == 100 and s["t"][0] == 0.0 and s["t"][-1] == states[-1].t  # thinned, ends kept
    assert len(s["q"][0]) == 6 and len(s["base_quaternion"][0]) == 4 and len(s["tau"][0]) == 6
    assert len(series["clearance"]["t"]) == len(series["clearance"]["min_distance"]) > 0
    assert http.get("/missions/recorded-one/series", params={"points": 1}).status_code == 422
    listing = http.get("/recordings").json()
    rec = next(r for r in listing["items"] if r["mission_id"] == "recorded-one")
    assert rec["mission"] == "/missions/recorded-one" and rec["state"] == "ok"
    r = http.get(rec["download"], headers={"Range": "bytes=0-7"})
    assert r.status_code == 206 and r.content == b"\x89MCAP0\r\n"
    assert http.get("/recordings/..%2Fapi.db").status_code == 404
    assert http.get("/recordings/nope.mcap").status_code == 404
    assert http.get("/playback").json() is None
    played = http.post(rec["play"]).json()
    assert played["recording"] == rec["name"] and played["missions"] == [f"recorded-one ({rec['name']})"]
    until(lambda: httpx.get(played["url"], timeout=5).status_code == 200, 15, "the playback viewer")
    assert http.get("/playback").json()["url"] == played["url"]


def test_system_says_where_things_are(api, http):
    x = http.get("/system").json()
    assert x["api"].startswith("api/") and x["bus"]["prefix"] == api.prefix
    assert x["bus"]["listen"] == [f"tcp/127.0.0.1:{api.bus_port}"]
    assert x["versions"]["flyalong"] and x["versions"]["eclipse-zenoh"] and x["token"] is True
    assert x["database"].startswith("sqlite:///") and x["viewer"].startswith("http://")


def test_the_page_needs_no_token_and_the_api_accepts_it_from_a_cookie(api):
    page = httpx.get(api.url + "/", headers={"Accept": "text/html"})
    assert page.status_code == 200 and "text/html" in page.headers["content-type"]
    assert '<script type="module" src="/ui/js/app.js">' in page.text
    assert httpx.get(api.url + "/ui/js/app.js").status_code == 200
    assert httpx.get(api.url + "/ui/vendor/VERSIONS.json").json()["uplot"]["license"] == "MIT"
    # A script asking for JSON gets the index, with the token like the rest.
    assert httpx.get(api.url + "/", headers={"Accept": "application/json"}).status_code == 401
    index = httpx.get(api.url + "/", headers={"Accept": "application/json",
                                             "Authorization": f"Bearer {TOKEN}"}).json()
    assert index["missions"] == "/missions" and index["events"] == "/events"
    assert httpx.get(api.url + "/missions", cookies={"flyalong_token": TOKEN}).status_code == 200
    wrong = httpx.get(api.url + "/missions", cookies={"flyalong_token": "nope"})
    assert wrong.status_code == 401 and wrong.json()["detail"] == "wrong token"
    with httpx.stream("GET", api.url + "/events", cookies={"flyalong_token": TOKEN}) as r:
        assert r.status_code == 200 and r.headers["content-type"].startswith("text/event-stream")
