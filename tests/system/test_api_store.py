"""The API's database on SQLite and on a real PostgreSQL: admission (idempotency, id conflicts,
the waiting bound under concurrency), event numbering and de-duplication, paging, migrations."""

from __future__ import annotations

import threading
import time

import pytest
from alembic.autogenerate import compare_metadata
from alembic.runtime.migration import MigrationContext

from services.api.db import current_revision
from services.api.models import Base
from services.api.store import Busy, IdConflict, IdempotencyMismatch, Store
from services.messages import MissionEvent, MissionSpec, load_mission
from tests.support.paths import PAPER

pytestmark = pytest.mark.system  # a real PostgreSQL server


@pytest.fixture
def store(database_url):
    s = Store(database_url)
    yield s
    s.close()


def spec(mission_id: str, **changes) -> MissionSpec:
    base = load_mission(PAPER).model_dump(exclude_none=True)
    return MissionSpec.model_validate({**base, "id": mission_id, **changes})


def ev(mission_id: str, kind: str, service: str = "kinematics/a", **kw) -> MissionEvent:
    return MissionEvent(mission_id=mission_id, kind=kind, service=service, wall_time=time.time(), **kw)


def test_migrations_build_exactly_the_models(store):
    assert current_revision(store.engine) == "0005_activity"
    with store.engine.connect() as conn:
        diff = compare_metadata(MigrationContext.configure(conn, opts={"compare_type": True}),
                                Base.metadata)
    assert diff == []
    Store(store.url).close()  # migrating again is a no-op


def test_admission_idempotency_and_conflicts(store):
    a = store.admit(spec("m1"), "h1", "key-1", 10)
    assert a.created and a.mission.status == "submitted"
    again = store.admit(spec("m1"), "h1", "key-1", 10)
    assert not again.created and again.mission.id == "m1"
    with pytest.raises(IdempotencyMismatch):
        store.admit(spec("m2"), "h2", "key-1", 10)
    assert not store.admit(spec("m1"), "other-body", None, 10).created  # same spec, same id
    with pytest.raises(IdConflict):
        store.admit(spec("m1", description="another"), "h3", None, 10)
    assert store.counts()["submitted"] == 1


def test_the_waiting_bound_holds_under_concurrent_admissions(store):
    results: list[str] = []
    lock = threading.Lock()

    def go(i: int) -> None:
        try:
            store.admit(spec(f"c{i}"), f"h{i}", None, 7)
            out = "ok"
        except Busy:
            out = "busy"
        with lock:
            results.append(out)

    threads = [threading.Thread(target=go, args=(i,)) for i in range(20)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert results.count("ok") == 7 and results.count("busy") == 13
    assert store.counts()["submitted"] == 7


def test_events_are_numbered_once_each_and_drive_the_status(store):
    store.admit(spec("m"), "h", None, 10)
    accepted = ev("m", "accepted", "planner/p")
    assert store.record_event(accepted).seq == 1
    assert store.record_event(accepted).seq is None  # heard twice: stored once
    assert store.record_event(ev("x-unknown", "accepted")).seq is None
    store.record_event(ev("m", "running", sim_time=0.0))
    store.record_event(ev("m", "planned", "planner/p"))
    m = store.get("m")
    assert m.status == "running" and m.started is not None and m.acknowledged
    store.record_event(ev("m", "completed", sim_time=85.0))
    m = store.get("m")
    assert (m.status, m.sim_time, m.last_seq) == ("completed", 85.0, 4) and m.ended is not None
    assert [s for s, _ in store.events_after("m", 0)] == [1, 2, 3, 4]
    assert [e.kind for _, e in store.events_after("m", 2)] == ["planned", "completed"]


def test_the_activity_is_stored_with_its_event_and_on_the_mission(store):
    store.admit(spec("act"), "h", None, 10)
    store.record_event(ev("act", "running", sim_time=0.0, activity="flying"))
    waiting = ev("act", "running", sim_time=2.5, activity="waiting-for-check", detail="behind")
    store.record_event(waiting)
    assert store.get("act").activity == "waiting-for-check"
    assert [e for _, e in store.events_after("act", 1)] == [waiting]  # read back whole
    store.record_event(ev("act", "completed", sim_time=9.0))
    assert store.get("act").activity is None


def test_concurrent_writers_number_events_without_gaps(store):
    store.admit(spec("busy"), "h", None, 10)

    def go(i: int) -> None:
        for j in range(10):
            store.record_event(ev("busy", "running", f"kinematics/{i}", sim_time=float(j)))

    threads = [threading.Thread(target=go, args=(i,)) for i in range(6)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert [s for s, _ in store.events_after("busy", 0)] == list(range(1, 61))


def test_an_artifact_noted_by_many_writers_at_once_is_one_row(store):
    """The follower and a GET of the file both note the recording the instant it is closed:
    on PostgreSQL two select-then-insert writers both found no row and the second insert broke
    the primary key (a 500 on the GET). Noting is an upsert ordered by the mission's row."""
    for round_ in range(5):
        mid = f"noted-{round_}"
        store.admit(spec(mid), f"h{round_}", None, 10)
        barrier = threading.Barrier(8)
        errors: list[BaseException] = []

        def go(i: int, mid: str = mid, barrier: threading.Barrier = barrier,
               errors: list[BaseException] = errors) -> None:
            barrier.wait()
            try:
                store.set_artifact(mid, "recording", f"/r/{mid}.mcap", "application/x-mcap", 100 + i)
            except BaseException as e:  # noqa: BLE001 - the failure is what is asserted
                errors.append(e)

        threads = [threading.Thread(target=go, args=(i,)) for i in range(8)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        assert errors == []
        noted = store.artifacts(mid)
        assert list(noted) == ["recording"] and 100 <= noted["recording"].size < 108


def test_pages_are_newest_first_and_complete(store):
    for i in range(7):
        store.admit(spec(f"p{i}", robot="chaser" if i % 2 else "other"), f"h{i}", None, 100)
    seen, cursor = [], None
    while True:
        rows, cursor = store.page(3, cursor)
        seen += [r.id for r in rows]
        if cursor is None:
            break
    assert seen == [f"p{i}" for i in reversed(range(7))]
    rows, _ = store.page(10, robot="other")
    assert [r.id for r in rows] == ["p6", "p4", "p2", "p0"]
    store.record_event(ev("p3", "failed", reason="collision"))
    assert [r.id for r in store.page(10, status="failed")[0]] == ["p3"]


def test_delete_removes_the_mission_and_its_events(store):
    store.admit(spec("d"), "h", None, 10)
    store.record_event(ev("d", "accepted", "planner/p"))
    store.set_artifact("d", "recording", "/nowhere/d.mcap", "application/x-mcap", 10)
    assert store.delete("d") == ["/nowhere/d.mcap"]
    assert store.get("d") is None and store.events_after("d", 0) == []
