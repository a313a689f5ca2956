"""A mission that no recorder can write: `flyalong up` (the API among its services) with its
one recorder pointed at a file instead of a directory. The mission flies on to its own verdict;
the recorder says it is not recorded, and so do the bus, the API (the mission's `recording`,
its GET /recording), the SSE stream (which ends without waiting for files), and, once the
recorder can write again, `flyalong recordings`."""

from __future__ import annotations

import functools
import json
import time

import httpx
import pytest

from services.api import sse
from services.messages import load_mission
from tests.support import sse_client, waits
from tests.support.missions import short_paper
from tests.support.paths import PAPER
from tests.support.system import System

pytestmark = pytest.mark.system

until = functools.partial(waits.until, timeout=60.0, what="condition", poll=0.1)


@pytest.fixture(scope="module")
def where(tmp_path_factory):
    path = tmp_path_factory.mktemp("not-recorded") / "recordings"
    path.write_text("a file, not a directory: nothing can be recorded here")
    return path


@pytest.fixture(scope="module")
def system(where):
    s = System(prefix="not-recorded", FLYALONG_RECORDINGS=str(where))
    s.start(timeout=120)
    yield s
    s.stop()



def light() -> dict:
    doc = short_paper(load_mission(PAPER)).model_dump(mode="json", exclude_none=True)
    del doc["id"]
    return {**doc, "realtime_factor": "Infinity", "state_rate_hz": 10.0,
            "description": "not recorded"}


def test_a_mission_no_recorder_can_write_flies_to_its_verdict_and_says_it_is_not_recorded(
        system, http, where):
    with system.bus() as bus:
        until(lambda: [i for _, i in bus.withdrawn("recorder")], what="the recorder out of the share")
        [(_, recorder)] = bus.alive("recorder")
    mid = http.post("/missions", json=light()).json()["id"]
    stamped = []
    with http.stream("GET", f"/missions/{mid}/events", timeout=httpx.Timeout(120, read=120)) as r:
        assert r.status_code == 200
        for message in sse_client.read(r):
            stamped.append((time.monotonic(), json.loads(message.data)))
    ended = time.monotonic()
    events = [e for _, e in stamped]
    kinds = [e["kind"] for e in events]
    # Its own outcome and verdict: the recorder's trouble changes neither.
    assert [k for k in kinds if k in ("completed", "failed", "cancelled")] == ["completed"], kinds
    [end_at] = [t for t, e in stamped if e["kind"] == "completed"]
    assert events[kinds.index("completed")]["verdict"] == "safe"
    [word] = [e for e in events if e["kind"] == "warning"]
    assert word["reason"] == "io" and word["service"] == f"recorder/{recorder}"
    assert f"cannot write in {where}" in word["detail"] and "not recorded" in word["detail"]
    assert "artifacts-ready" not in kinds and "released" not in kinds
    assert not [e for e in events if e["kind"] == "claimed" and e["service"].startswith("recorder/")]
    # The stream did not wait for files that will not come (it would for FILES_WAIT, the
    # recorder being alive): it ended as soon as the end was sent.
    assert ended - end_at < sse.FILES_WAIT, (ended - end_at, kinds)

    m = http.get(f"/missions/{mid}").json()
    assert m["status"] == "completed" and m["verdict"] == "safe" and m["summary"] is not None
    assert m["recording"]["state"] == "not-recorded"
    assert m["recording"]["reason"] == word["detail"]
    assert "recording" not in m["artifacts"]
    for path in ("recording", "states.csv"):
        r = http.get(f"/missions/{mid}/{path}")
        assert r.status_code == 404 and r.headers["content-type"] == "application/problem+json"
        problem = r.json()
        assert problem["type"].endswith("not-recorded") and problem["title"] == "Mission not recorded"
        assert word["detail"] in problem["detail"]

    # Once it can write there again, the recorder leaves its note: `flyalong recordings` lists
    # the mission as not recorded, with its outcome and why.
    where.unlink()
    with system.bus() as bus:
        until(lambda: not bus.withdrawn("recorder"), what="the recorder back in the share")
    until(lambda: list(where.glob(f"{mid}-*.not-recorded.json")), what="the recorder's note")
    out = system.run("recordings", str(where))
    assert out.returncode == 0, out.stderr
    [line] = [x for x in out.stdout.splitlines() if x.startswith(mid)]
    assert "completed" in line and "[not recorded: recorder: cannot write in" in line and "safe" in line
