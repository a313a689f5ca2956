"""The database operations the API needs, each one transaction. Thread-safe (one engine,
sessions per call): the routes run in FastAPI's thread pool, the follower on its own thread.
"""

from __future__ import annotations

import base64
import binascii
import contextlib
import datetime as dt
import hashlib
import json
import threading
from collections.abc import Iterator, Sequence
from concurrent.futures import Future
from contextlib import contextmanager
from dataclasses import dataclass

import sqlalchemy
import sqlalchemy.exc
from sqlalchemy import delete, func, insert, or_, select, text
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session, sessionmaker

from services.messages import CollisionSummary, MissionEvent, MissionSpec, MissionSummary, acknowledges

from . import lifecycle
from .batch import GroupCommit
from .db import ADMISSION_LOCK, connect, migrate
from .models import Artifact, Event, Mission
from .submission import spec_document, spec_hash, stored_form

VERDICTS = ("safe", "clearance-violated", "collision", "unchecked")


def now() -> dt.datetime:
    return dt.datetime.now(dt.UTC)



# What a database that is down, unreachable or full raises (the driver's error wrapped by
# SQLAlchemy, or no connection from the pool in time): the request is answered 503, the bus's
# message is kept and tried again; nothing is acknowledged that was not stored.
UNAVAILABLE: tuple[type[Exception], ...] = (sqlalchemy.exc.OperationalError,
                                            sqlalchemy.exc.InterfaceError,
                                            sqlalchemy.exc.TimeoutError)

class IdConflict(Exception):
    """The id is taken by another spec."""


class IdempotencyMismatch(Exception):
    """The Idempotency-Key was used with another body."""

    def __init__(self, mission_id: str) -> None:
        super().__init__(mission_id)
        self.mission_id = mission_id


class Busy(Exception):
    """Too many missions wait already."""

    def __init__(self, waiting: int) -> None:
        super().__init__(waiting)
        self.waiting = waiting


class BadCursor(ValueError):
    pass


@dataclass(frozen=True)
class Admission:
    mission: Mission
    created: bool  # False: the same submission again (the mission it made is returned)


@dataclass(frozen=True)
class AdmitRequest:
    spec: MissionSpec
    request_hash: str
    idempotency_key: str | None
    max_waiting: int
    origin: str = "api"


@dataclass(frozen=True)
class Recorded:
    """An event stored (seq), or heard before (seq None)."""

    seq: int | None
    step: lifecycle.Step | None


def fingerprint(e: MissionEvent) -> str:
    return hashlib.sha256(e.model_dump_json().encode()).hexdigest()


def encode_cursor(created: dt.datetime, mission_id: str) -> str:
    raw = json.dumps([created.isoformat(), mission_id], separators=(",", ":")).encode()
    return base64.urlsafe_b64encode(raw).decode().rstrip("=")


def decode_cursor(cursor: str) -> tuple[dt.datetime, str]:
    try:
        raw = base64.urlsafe_b64decode(cursor + "=" * (-len(cursor) % 4))
        created, mission_id = json.loads(raw)
        when = dt.datetime.fromisoformat(created)
        if when.tzinfo is None or not isinstance(mission_id, str):
            raise ValueError
        return when, mission_id
    except (ValueError, TypeError, binascii.Error, UnicodeDecodeError):
        raise BadCursor("not a cursor this API gave out (use next_cursor of the previous page)") from None


def to_event(row: Event) -> MissionEvent:
    doc = {"mission_id": row.mission_id, "kind": row.kind, "service": row.service,
           "wall_time": row.wall_time, "sim_time": row.sim_time, "reason": row.reason,
           "detail": row.detail}
    if row.verdict is not None:
        doc["verdict"] = row.verdict
    if row.attempt is not None:
        doc["attempt"], doc["attempts"] = row.attempt, row.attempts
    if row.activity is not None:
        doc["activity"] = row.activity
    return MissionEvent.model_validate(doc)


def progress_of(m: Mission) -> lifecycle.Progress:
    return lifecycle.Progress(m.status, m.holder, m.reason, m.detail, m.verdict, m.sim_time,
                              m.activity)


class Store:
    def __init__(self, url: str, migrate_schema: bool = True) -> None:
        self.url = url
        self.engine, self.writer = connect(url)
        if migrate_schema:
            migrate(self.engine)
        self._read = sessionmaker(self.engine, expire_on_commit=False)
        self._write = sessionmaker(self.writer, expire_on_commit=False)
        self.backend = self.engine.dialect.name
        # SQLite has one writer at a time: this process's writers take turns here rather than
        # in SQLite's busy handler, whose sleeps (up to 100 ms each) would idle the lock.
        self._write_turn = threading.Lock() if self.backend == "sqlite" else contextlib.nullcontext()
        self._admissions: GroupCommit[AdmitRequest, Admission] = GroupCommit(
            self._admit_round, name="admissions")

    def close(self) -> None:
        self._admissions.close()
        self.engine.dispose()

    @contextmanager
    def reading(self) -> Iterator[Session]:
        with self._read() as s, s.begin():
            yield s

    @contextmanager
    def writing(self) -> Iterator[Session]:
        with self._write_turn, self._write() as s, s.begin():
            yield s

    def ping(self) -> None:
        with self.reading() as s:
            s.execute(text("SELECT 1"))

    # --- missions -------------------------------------------------------------------------

    def admit(self, spec: MissionSpec, request_hash: str, idempotency_key: str | None,
              max_waiting: int, origin: str = "api") -> Admission:
        """Store a new mission, or find the one this same submission made before; returns
        once it is committed. Raises IdempotencyMismatch, IdConflict or Busy."""
        return self.admit_later(spec, request_hash, idempotency_key, max_waiting, origin).result()

    def admit_later(self, spec: MissionSpec, request_hash: str, idempotency_key: str | None,
                    max_waiting: int, origin: str = "api") -> Future:
        """As admit, the Admission a future's: answered once its round has committed."""
        return self._admissions.submit(AdmitRequest(spec, request_hash, idempotency_key,
                                                    max_waiting, origin))

    def _admit_round(self, requests: Sequence[AdmitRequest]) -> list[Admission | Exception]:
        """One round of admissions in one transaction, in their order (group commit). A row
        that another writer stored meanwhile (a spec from the bus of the same id) fails the
        whole insert: each request is then admitted alone, so that only its own fails."""
        try:
            return self._admit_together(requests)
        except IntegrityError:
            if len(requests) == 1:
                raise
        out: list[Admission | Exception] = []
        for r in requests:
            try:
                out.extend(self._admit_together([r]))
            except IntegrityError as err:
                out.append(err)
        return out

    def _admit_together(self, requests: Sequence[AdmitRequest]) -> list[Admission | Exception]:
        keys = [r.idempotency_key for r in requests if r.idempotency_key is not None]
        ids = list({r.spec.id for r in requests})
        # Core statements on the writer's connection, not the ORM session: a round is a few
        # statements whatever its size, and the ORM's own work per statement was most of it.
        with self._write_turn, self.writer.begin() as conn:
            if self.backend == "postgresql":
                # Count-then-insert must not interleave between API processes.
                conn.execute(text("SELECT pg_advisory_xact_lock(:k)"), {"k": ADMISSION_LOCK})
            # The ids and keys taken, asked without loading rows (most are not): the rows of
            # the few that are, then.
            taken = set(conn.execute(
                select(Mission.id).where(Mission.id.in_(ids) | Mission.idempotency_key.in_(keys))
                if keys else select(Mission.id).where(Mission.id.in_(ids))).scalars())
            by_key: dict[str | None, Mission] = {}
            by_id: dict[str, Mission] = {}
            if taken:
                with Session(conn, expire_on_commit=False) as s:
                    for m in s.scalars(select(Mission).where(Mission.id.in_(taken))):
                        by_id[m.id] = m
                        if m.idempotency_key is not None:
                            by_key[m.idempotency_key] = m
                    s.expunge_all()
            # A sweep's runs fly on Ray, not on the live services: they do not wait for them.
            waiting = conn.execute(
                select(func.count()).select_from(Mission).where(
                    Mission.status.in_(lifecycle.WAITING), Mission.origin != "sweep")).scalar() or 0
            out: list[Admission | Exception] = []
            rows: list[dict] = []
            last = now()
            for r in requests:
                prior = by_key.get(r.idempotency_key) if r.idempotency_key is not None else None
                if prior is not None:
                    out.append(Admission(prior, False) if prior.request_hash == r.request_hash
                               else IdempotencyMismatch(prior.id))
                    continue
                digest, document = stored_form(r.spec)
                prior = by_id.get(r.spec.id)
                if prior is not None:
                    out.append(Admission(prior, False) if prior.spec_hash == digest
                               else IdConflict(r.spec.id))
                    continue
                if waiting >= r.max_waiting:
                    out.append(Busy(waiting))
                    continue
                # Strictly later than the one before: a listing's order is the admissions' order.
                last = max(now(), last + dt.timedelta(microseconds=1)) if rows else last
                row = dict(id=r.spec.id, created=last, updated=last, origin=r.origin,
                           status="submitted", reason=None, detail="", verdict=None,
                           robot=r.spec.robot, description=r.spec.description, spec=document,
                           spec_hash=digest, request_hash=r.request_hash,
                           idempotency_key=r.idempotency_key, last_seq=0, acknowledged=False)
                rows.append(row)
                m = Mission(**row)
                by_id[m.id] = m
                if m.idempotency_key is not None:
                    by_key[m.idempotency_key] = m
                waiting += 1
                out.append(Admission(m, True))
            if rows:  # one INSERT for the round (executemany: one statement on PostgreSQL too)
                conn.execute(insert(Mission), rows)
        return out

    def record_spec(self, spec: MissionSpec, origin: str = "bus") -> str | None:
        """A spec seen on the bus (published by someone else): remembered as a mission of
        origin "bus" (or "sweep": a run of a sweep); "new", or the status of the run it
        replaced (below). None if the id is known already and its mission not over.

        A spec for a mission that has ended is that mission flown again (the planner takes
        it as a new submission, the recorder writes a new file): the row starts over as the
        new run, its events, summary, verdict and artifact rows of the run before dropped
        (that run's recording stays among the recordings). Its events go on numbering from
        the last one, so a follower of its event stream misses none of the new run's."""
        known = self.get(spec.id)
        if known is not None and known.status not in lifecycle.TERMINAL:
            # Most specs heard: this API's own, just admitted. Read, not locked for writing
            # (an end stored meanwhile is as if the spec had come a moment before it).
            return None
        t = now()
        try:
            with self.writing() as s:
                m = s.get(Mission, spec.id, with_for_update=True)
                if m is not None:
                    if m.status not in lifecycle.TERMINAL:
                        return None
                    ended = m.status
                    s.execute(delete(Event).where(Event.mission_id == spec.id))
                    s.execute(delete(Artifact).where(Artifact.mission_id == spec.id))
                    m.created = m.updated = t
                    m.origin, m.status, m.reason, m.detail, m.verdict = origin, "submitted", None, "", None
                    m.robot, m.description = spec.robot, spec.description
                    m.spec, m.spec_hash = spec_document(spec), spec_hash(spec)
                    m.holder = m.sim_time = m.cancel_requested = m.started = m.ended = None
                    m.activity = None
                    m.summary = m.collision = None
                    m.acknowledged = False
                    return ended
                s.add(Mission(id=spec.id, created=t, updated=t, origin=origin, status="submitted",
                              detail="", robot=spec.robot, description=spec.description,
                              spec=spec_document(spec), spec_hash=spec_hash(spec), last_seq=0,
                              acknowledged=False))
            return "new"
        except IntegrityError:  # a POST of the same id won the race
            return None

    def get(self, mission_id: str) -> Mission | None:
        with self.reading() as s:
            return s.get(Mission, mission_id)

    def page(self, limit: int, cursor: str | None = None, status: str | None = None,
             verdict: str | None = None, robot: str | None = None,
             search: str | None = None) -> tuple[list[Mission], str | None]:
        """Newest first; the cursor is the (created, id) of the last row of the previous page.
        `search`: part of the id."""
        q = select(Mission)
        if search:
            q = q.where(Mission.id.contains(search, autoescape=True))
        if status is not None:
            q = q.where(Mission.status == status)
        if verdict is not None:
            q = q.where(Mission.verdict == verdict)
        if robot is not None:
            q = q.where(Mission.robot == robot)
        if cursor is not None:
            created, mid = decode_cursor(cursor)
            q = q.where(or_(Mission.created < created, (Mission.created == created) & (Mission.id < mid)))
        q = q.order_by(Mission.created.desc(), Mission.id.desc()).limit(limit + 1)
        with self.reading() as s:
            rows = list(s.scalars(q))
        more = len(rows) > limit
        rows = rows[:limit]
        return rows, encode_cursor(rows[-1].created, rows[-1].id) if more and rows else None

    def changed_since(self, since: dt.datetime, limit: int = 200) -> list[Mission]:
        """Missions updated at or after `since`, oldest change first (the dashboard's feed)."""
        with self.reading() as s:
            return list(s.scalars(select(Mission).where(Mission.updated >= since)
                                  .order_by(Mission.updated, Mission.id).limit(limit)))

    def unfinished(self) -> list[Mission]:
        with self.reading() as s:
            return list(s.scalars(select(Mission).where(Mission.status.in_(lifecycle.ACTIVE))
                                  .order_by(Mission.created)))

    def unacknowledged(self) -> list[Mission]:
        with self.reading() as s:
            return list(s.scalars(select(Mission).where(
                Mission.origin == "api", Mission.acknowledged.is_(False),
                Mission.status.in_(lifecycle.ACTIVE))))

    def cancelling(self) -> list[Mission]:
        with self.reading() as s:
            return list(s.scalars(select(Mission).where(Mission.cancel_requested.is_not(None),
                                                        Mission.status.in_(lifecycle.ACTIVE))))

    def request_cancel(self, mission_id: str) -> Mission | None:
        with self.writing() as s:
            m = s.get(Mission, mission_id)
            if m is None:
                return None
            if m.status in lifecycle.ACTIVE and m.cancel_requested is None:
                m.cancel_requested = m.updated = now()
            return m

    def counts(self) -> dict[str, int]:
        with self.reading() as s:
            rows = s.execute(select(Mission.status, func.count()).group_by(Mission.status)).all()
        out = dict.fromkeys(lifecycle.STATUSES, 0)
        out.update({status: n for status, n in rows})
        return out

    def delete(self, mission_id: str) -> list[str]:
        """Remove a mission, its events and artifact rows; the artifact paths it had."""
        with self.writing() as s:
            paths = list(s.scalars(select(Artifact.path).where(Artifact.mission_id == mission_id)))
            s.execute(delete(Event).where(Event.mission_id == mission_id))
            s.execute(delete(Artifact).where(Artifact.mission_id == mission_id))
            s.execute(delete(Mission).where(Mission.id == mission_id))
        return paths

    # --- events ---------------------------------------------------------------------------

    def record_event(self, e: MissionEvent) -> Recorded:
        """Number and store an event, and move the mission's status. Unknown missions and
        events heard before give Recorded(None, None)."""
        fp = fingerprint(e)
        for _attempt in range(5):
            try:
                with self.writing() as s:
                    # The row lock (PostgreSQL; SQLite's write lock is taken already) orders
                    # writers of one mission: the status is advanced from what is current.
                    m = s.get(Mission, e.mission_id, with_for_update=True)
                    if m is None:
                        return Recorded(None, None)
                    seq = m.last_seq + 1
                    t = now()
                    s.add(Event(mission_id=e.mission_id, seq=seq, kind=e.kind, service=e.service,
                                wall_time=e.wall_time, sim_time=e.sim_time, reason=e.reason,
                                detail=e.detail, verdict=e.verdict, attempt=e.attempt,
                                attempts=e.attempts, activity=e.activity, fingerprint=fp,
                                received=t))
                    step = lifecycle.advance(progress_of(m), e)
                    p = step.progress
                    m.last_seq = seq
                    m.status, m.holder, m.reason, m.detail = p.status, p.holder, p.reason, p.detail
                    m.verdict, m.sim_time, m.updated = p.verdict, p.sim_time, t
                    m.activity = p.activity
                    m.acknowledged = m.acknowledged or acknowledges(e)
                    if step.started and m.started is None:
                        m.started = t
                    if step.ended:
                        m.ended = t
                    s.flush()  # a duplicate fails here, inside the retry
                return Recorded(seq, step)
            except IntegrityError:
                if self._heard(e.mission_id, fp):
                    return Recorded(None, None)  # heard before (or by another writer just now)
        raise RuntimeError(f"could not store an event of {e.mission_id} after 5 attempts")

    def _heard(self, mission_id: str, fp: str) -> bool:
        with self.reading() as s:
            return s.scalar(select(Event.id).where(Event.mission_id == mission_id,
                                                   Event.fingerprint == fp)) is not None

    def events_after(self, mission_id: str, after: int, limit: int = 1000) -> list[tuple[int, MissionEvent]]:
        with self.reading() as s:
            rows = s.scalars(select(Event).where(Event.mission_id == mission_id, Event.seq > after)
                             .order_by(Event.seq).limit(limit))
            return [(r.seq, to_event(r)) for r in rows]

    def follow(self, mission_id: str, after: int, limit: int = 1000
               ) -> tuple[list[tuple[int, MissionEvent]], Mission | None]:
        """The events after `after` and the mission as it is, read together (an SSE channel's
        one question per wake-up): None if there is no such mission."""
        with self.reading() as s:
            m = s.get(Mission, mission_id)
            if m is None:
                return [], None
            rows = s.scalars(select(Event).where(Event.mission_id == mission_id, Event.seq > after)
                             .order_by(Event.seq).limit(limit))
            return [(r.seq, to_event(r)) for r in rows], m

    def timeline(self, mission_id: str) -> list[tuple[int, dt.datetime, MissionEvent]]:
        with self.reading() as s:
            rows = s.scalars(select(Event).where(Event.mission_id == mission_id).order_by(Event.seq))
            return [(r.seq, r.received, to_event(r)) for r in rows]

    def record_summary(self, summary: MissionSummary) -> bool:
        with self.writing() as s:
            m = s.get(Mission, summary.mission_id)
            if m is None:
                return False
            m.summary = json.loads(summary.model_dump_json())
            m.collision = json.loads(summary.collision.model_dump_json()) \
                if getattr(summary, "collision", None) is not None else m.collision
            if m.verdict is None and summary.verdict in VERDICTS:
                m.verdict = summary.verdict
            m.updated = now()
            return True

    def record_verdict(self, mission_id: str, verdict: CollisionSummary) -> bool:
        with self.writing() as s:
            m = s.get(Mission, mission_id)
            if m is None:
                return False
            m.collision = json.loads(verdict.model_dump_json())
            if m.verdict is None:  # the terminal event's verdict, when it comes, has the last word
                m.verdict = verdict.verdict
            m.updated = now()
            return True

    # --- artifacts ------------------------------------------------------------------------

    def set_artifact(self, mission_id: str, name: str, path: str, media_type: str, size: int) -> None:
        with self.writing() as s:
            # The mission's row lock orders the writers of its artifacts (the follower and a
            # GET both note a recording the instant it closes): without it two find no row
            # and the second insert breaks the primary key on PostgreSQL.
            if s.get(Mission, mission_id, with_for_update=True) is None:
                return
            a = s.get(Artifact, (mission_id, name))
            if a is None:
                s.add(Artifact(mission_id=mission_id, name=name, path=path, media_type=media_type,
                               size=size, created=now()))
            else:
                a.path, a.media_type, a.size = path, media_type, size

    def artifacts(self, mission_id: str) -> dict[str, Artifact]:
        with self.reading() as s:
            return {a.name: a for a in s.scalars(select(Artifact).where(Artifact.mission_id == mission_id))}
