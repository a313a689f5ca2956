"""Group commit under a crash: the API killed (-9) while 8 clients submit, on SQLite and on
PostgreSQL. Every submission it acknowledged (202) is in the database afterwards, and each
client's missions were stored in the order it sent them; what it had not answered may or may
not be there, never half of a round."""

from __future__ import annotations

import threading
import time

import httpx
import pytest
from sqlalchemy import select

from services.api.models import Mission
from services.api.store import Store
from tests.support.api_process import ApiProcess

pytestmark = pytest.mark.system  # an API process, a PostgreSQL server

CLIENTS = 8


def test_a_crash_mid_submissions_loses_nothing_acknowledged(database_url):
    api = ApiProcess(database_url, FLYALONG_API_MAX_WAITING="1000000").start()
    acknowledged: list[list[str]] = [[] for _ in range(CLIENTS)]
    stop = threading.Event()

    def submit(k: int) -> None:
        with api.client() as http:
            while not stop.is_set():
                try:
                    r = http.post("/missions", json={"preset": "paper-circle"})
                except httpx.HTTPError:
                    return  # the API is gone: this one was not acknowledged
                if r.status_code == 202:
                    acknowledged[k].append(r.json()["id"])

    threads = [threading.Thread(target=submit, args=(k,)) for k in range(CLIENTS)]
    try:
        for t in threads:
            t.start()
        deadline = time.monotonic() + 30
        while sum(map(len, acknowledged)) < 200 and time.monotonic() < deadline:
            time.sleep(0.05)
        api.kill()
    finally:
        stop.set()
        for t in threads:
            t.join(timeout=30)
        api.stop()
    assert sum(map(len, acknowledged)) >= 200
    store = Store(database_url)
    try:
        with store.reading() as s:
            created = {mid: when for mid, when in s.execute(select(Mission.id, Mission.created))}
    finally:
        store.close()
    for ids in acknowledged:
        assert set(ids) <= set(created)  # nothing acknowledged was lost
        times = [created[i] for i in ids]
        assert times == sorted(times) and len(set(times)) == len(times)  # stored in the order sent
