"""Group commit (services/api/batch.py) and the admissions it does: rounds gather what queued
meanwhile, in its order; a round that fails answers every caller of it with the error and
stores nothing of it, so no mission is acknowledged that is not stored."""

from __future__ import annotations

import threading
from concurrent.futures import wait

import pytest
import sqlalchemy.exc
from sqlalchemy import event, select

from services.api.batch import Closed, GroupCommit
from services.api.models import Mission
from services.api.store import Busy, IdConflict, Store
from services.messages import MissionSpec, load_mission
from tests.support.paths import PAPER


def spec(mission_id: str, **changes) -> MissionSpec:
    base = load_mission(PAPER).model_dump(exclude_none=True)
    return MissionSpec.model_validate({**base, "id": mission_id, **changes})


def test_rounds_take_what_queued_meanwhile_in_order():
    gate = threading.Event()
    rounds: list[list[int]] = []

    def run(items):
        gate.wait(10)  # the first round holds the writer while the rest queue
        rounds.append(list(items))
        return [i * 10 for i in items]

    gc: GroupCommit[int, int] = GroupCommit(run)
    futures = [gc.submit(i) for i in range(40)]
    gate.set()
    assert [f.result(10) for f in futures] == [i * 10 for i in range(40)]
    assert [i for r in rounds for i in r] == list(range(40))  # each once, in order
    assert len(rounds) < 40 and max(len(r) for r in rounds) > 1  # gathered, not one by one
    gc.close()
    assert isinstance(gc.submit(1).exception(1), Closed)


def test_a_failed_round_answers_each_of_its_callers_with_the_error():
    gate, entered = threading.Event(), threading.Event()
    calls = 0

    def run(items):
        nonlocal calls
        calls += 1
        entered.set()
        gate.wait(10)
        if calls == 2:
            raise sqlalchemy.exc.OperationalError("INSERT", {}, Exception("disk I/O error"))
        return [ValueError(f"item {i}") if i == 99 else i for i in items]

    gc: GroupCommit[int, int] = GroupCommit(run)
    first = gc.submit(0)  # round 1, held
    assert entered.wait(10)
    second = [gc.submit(i) for i in range(1, 6)]  # round 2 (queued behind it): fails
    gate.set()
    assert first.result(10) == 0
    wait(second, 10)
    assert all(isinstance(f.exception(), sqlalchemy.exc.OperationalError) for f in second)
    ok, bad = gc.submit(7), gc.submit(99)
    assert ok.result(10) == 7  # the writer goes on
    assert isinstance(bad.exception(10), ValueError)  # an item's own error is that item's only
    gc.close()


@pytest.fixture
def store(tmp_path):
    s = Store(f"sqlite:///{tmp_path / 'api.db'}")
    yield s
    s.close()


def stored(store: Store) -> set[str]:
    with store.reading() as s:
        return set(s.scalars(select(Mission.id)))


def hold_writer(store: Store) -> tuple[threading.Event, threading.Lock]:
    """The writer, once in its next round, waits for the lock returned (held): what is
    submitted meanwhile queues for the round after, all of it together."""
    entered, held = threading.Event(), threading.Lock()
    held.acquire()
    real = store._admit_round

    def gated(requests):
        entered.set()
        with held:
            return real(requests)

    store._admissions._run = gated
    return entered, held


def test_a_database_error_mid_round_keeps_nothing_of_that_round(store):
    store.admit(spec("before"), "h0", None, 100)

    @event.listens_for(store.writer, "before_cursor_execute")
    def _insert_fails(conn, cursor, statement, parameters, context, executemany):
        # The round's INSERT, after its reads and count: the database fails mid-round.
        if statement.startswith("INSERT INTO missions") and "lost-3" in repr(parameters):
            raise sqlalchemy.exc.OperationalError(statement, parameters, Exception("disk full"))

    entered, held = hold_writer(store)
    first = store.admit_later(spec("first"), "h1", None, 100)
    assert entered.wait(10)
    batch = [store.admit_later(spec(f"lost-{i}"), f"l{i}", None, 100) for i in range(6)]
    held.release()
    assert first.result(10).created
    wait(batch, 10)
    assert all(isinstance(f.exception(), sqlalchemy.exc.OperationalError) for f in batch)
    assert stored(store) == {"before", "first"}  # none of the failed round, all that was answered
    again = store.admit(spec("lost-0"), "l0", None, 100)  # the writer goes on; a retry is admitted
    assert again.created and stored(store) == {"before", "first", "lost-0"}


def test_a_round_keeps_each_admissions_own_answer_and_the_order(store):
    store.admit(spec("taken"), "h", None, 100)
    entered, held = hold_writer(store)
    blocker = store.admit_later(spec("blocker"), "b", None, 100)
    assert entered.wait(10)
    futures = [store.admit_later(spec(f"m{i}"), f"h{i}", f"key-{i % 3}" if i < 6 else None, 9)
               for i in range(10)]
    conflict = store.admit_later(spec("taken", description="another"), "x", None, 100)
    again = store.admit_later(spec("m7"), "h7", None, 100)  # m7 again, in the same round
    held.release()
    assert blocker.result(10).created
    out = [f.exception(10) or f.result() for f in futures]
    # key-0, key-1, key-2 used by m0, m1, m2: m3..m5 reuse them with another body.
    assert [type(o).__name__ for o in out[:6]] == ["Admission"] * 3 + ["IdempotencyMismatch"] * 3
    # At most 9 waiting: taken, blocker, m0-m2 are 5; m6..m9 make 9; none is refused yet.
    assert all(o.created for o in out[6:])
    assert isinstance(conflict.exception(10), IdConflict)
    assert not again.result(10).created and again.result().mission.id == "m7"
    with pytest.raises(Busy):
        store.admit(spec("one-more"), "h", None, 9)
    listed, _ = store.page(50)
    ids = [m.id for m in reversed(listed)]  # oldest first: the admissions' order
    assert ids == ["taken", "blocker", "m0", "m1", "m2", "m6", "m7", "m8", "m9"]
