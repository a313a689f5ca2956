"""The database tables (SQLAlchemy 2). Changing one needs a migration: services/api/migrations
(tests/test_api_store.py checks that the migrations build exactly these tables)."""

from __future__ import annotations

import datetime as dt

from sqlalchemy import (
    JSON,
    BigInteger,
    Boolean,
    DateTime,
    Float,
    ForeignKey,
    Index,
    Integer,
    MetaData,
    String,
    Text,
    TypeDecorator,
    UniqueConstraint,
)
from sqlalchemy.dialects.postgresql import JSONB
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column

NAMING = {"ix": "ix_%(column_0_label)s", "uq": "uq_%(table_name)s_%(column_0_name)s",
          "ck": "ck_%(table_name)s_%(constraint_name)s",
          "fk": "fk_%(table_name)s_%(column_0_name)s_%(referred_table_name)s",
          "pk": "pk_%(table_name)s"}
Json = JSON().with_variant(JSONB(), "postgresql")


class UTC(TypeDecorator):
    """Aware UTC datetimes in, aware UTC datetimes out, on every backend (SQLite keeps no
    zone: it stores the naive UTC time, which also sorts right)."""

    impl = DateTime
    cache_ok = True

    def process_bind_param(self, value, dialect):
        if value is None:
            return None
        if value.tzinfo is None:
            raise ValueError("naive datetime given to a UTC column")
        return value.astimezone(dt.UTC).replace(tzinfo=None)

    def process_result_value(self, value, dialect):
        if value is None:
            return None
        return value.replace(tzinfo=dt.UTC) if value.tzinfo is None else value.astimezone(dt.UTC)


class Base(DeclarativeBase):
    metadata = MetaData(naming_convention=NAMING)


class Mission(Base):
    __tablename__ = "missions"

    id: Mapped[str] = mapped_column(String(63), primary_key=True)
    created: Mapped[dt.datetime] = mapped_column(UTC())
    updated: Mapped[dt.datetime] = mapped_column(UTC())
    # Where the mission came from: "api" (POSTed here: the API sees its spec through) or
    # "bus" (someone else published the spec; the API only records it).
    origin: Mapped[str] = mapped_column(String(8), default="api")
    status: Mapped[str] = mapped_column(String(16), index=True)
    reason: Mapped[str | None] = mapped_column(String(32))
    detail: Mapped[str] = mapped_column(Text, default="")
    verdict: Mapped[str | None] = mapped_column(String(24), index=True)
    robot: Mapped[str] = mapped_column(String(255), index=True)
    description: Mapped[str] = mapped_column(Text, default="")
    spec: Mapped[dict] = mapped_column(Json)
    spec_hash: Mapped[str] = mapped_column(String(64))
    request_hash: Mapped[str | None] = mapped_column(String(64))
    idempotency_key: Mapped[str | None] = mapped_column(String(255), unique=True)
    holder: Mapped[str | None] = mapped_column(String(255))
    sim_time: Mapped[float | None] = mapped_column(Float)
    activity: Mapped[str | None] = mapped_column(String(24))  # what it does now; None once ended
    last_seq: Mapped[int] = mapped_column(Integer, default=0)
    acknowledged: Mapped[bool] = mapped_column(Boolean, default=False)
    cancel_requested: Mapped[dt.datetime | None] = mapped_column(UTC())
    started: Mapped[dt.datetime | None] = mapped_column(UTC())
    ended: Mapped[dt.datetime | None] = mapped_column(UTC())
    summary: Mapped[dict | None] = mapped_column(Json)
    collision: Mapped[dict | None] = mapped_column(Json)

    # Listing pages newest first on (created, id): the cursor's order, never OFFSET. The
    # missions waiting to fly (every admission counts them) counted from (status, origin).
    __table_args__ = (Index("ix_missions_created_id", "created", "id"),
                      Index("ix_missions_status_origin", "status", "origin"))


class Event(Base):
    """One MissionEvent, numbered per mission (seq 1, 2, ...: the SSE id)."""

    __tablename__ = "mission_events"

    id: Mapped[int] = mapped_column(BigInteger().with_variant(Integer(), "sqlite"), primary_key=True,
                                    autoincrement=True)
    mission_id: Mapped[str] = mapped_column(ForeignKey("missions.id", ondelete="CASCADE"))
    seq: Mapped[int] = mapped_column(Integer)
    kind: Mapped[str] = mapped_column(String(16))
    service: Mapped[str] = mapped_column(String(255))
    wall_time: Mapped[float] = mapped_column(Float)
    sim_time: Mapped[float | None] = mapped_column(Float)
    reason: Mapped[str | None] = mapped_column(String(32))
    detail: Mapped[str] = mapped_column(Text, default="")
    verdict: Mapped[str | None] = mapped_column(String(24))
    attempt: Mapped[int | None] = mapped_column(Integer)  # of a mission that may be flown again
    attempts: Mapped[int | None] = mapped_column(Integer)
    activity: Mapped[str | None] = mapped_column(String(24))  # MissionEvent.activity
    # The same event heard twice (a re-delivery, the recording read back after a restart,
    # a second API instance) is stored once.
    fingerprint: Mapped[str] = mapped_column(String(64))
    received: Mapped[dt.datetime] = mapped_column(UTC())

    __table_args__ = (UniqueConstraint("mission_id", "seq", name="uq_mission_events_mission_seq"),
                      UniqueConstraint("mission_id", "fingerprint",
                                       name="uq_mission_events_mission_fingerprint"))


class Artifact(Base):
    """A file of a mission: its recording, its text log, a plot."""

    __tablename__ = "artifacts"

    mission_id: Mapped[str] = mapped_column(ForeignKey("missions.id", ondelete="CASCADE"),
                                            primary_key=True)
    name: Mapped[str] = mapped_column(String(64), primary_key=True)  # recording, states.csv, joints.png
    path: Mapped[str] = mapped_column(Text)
    media_type: Mapped[str] = mapped_column(String(64))
    size: Mapped[int] = mapped_column(BigInteger)
    created: Mapped[dt.datetime] = mapped_column(UTC())


class Sweep(Base):
    """A parameter sweep (services.sweep): its file, the base mission after its overrides,
    and its report once the runs have ended."""

    __tablename__ = "sweeps"

    id: Mapped[str] = mapped_column(String(63), primary_key=True)
    created: Mapped[dt.datetime] = mapped_column(UTC())
    updated: Mapped[dt.datetime] = mapped_column(UTC())
    status: Mapped[str] = mapped_column(String(16), index=True)  # pending, running, done, interrupted
    description: Mapped[str] = mapped_column(Text, default="")
    seed: Mapped[int] = mapped_column(BigInteger)
    runs: Mapped[int] = mapped_column(Integer)
    spec: Mapped[dict] = mapped_column(Json)  # the SweepSpec as given
    base: Mapped[dict] = mapped_column(Json)  # the base MissionSpec, overrides applied
    out_dir: Mapped[str] = mapped_column(Text)  # its recordings and report
    report: Mapped[dict | None] = mapped_column(Json)

    __table_args__ = (Index("ix_sweeps_created_id", "created", "id"),)


class SweepRun(Base):
    """One run of a sweep: its concrete spec and seed (stored before it is dispatched), then
    how it ended. Its mission (mission_id) is a row of `missions` too, origin "sweep"."""

    __tablename__ = "sweep_runs"

    sweep_id: Mapped[str] = mapped_column(ForeignKey("sweeps.id", ondelete="CASCADE"), primary_key=True)
    idx: Mapped[int] = mapped_column(Integer, primary_key=True)
    mission_id: Mapped[str] = mapped_column(String(63), unique=True)
    seed: Mapped[int] = mapped_column(BigInteger)
    dispersed: Mapped[dict] = mapped_column(Json)  # path -> value
    spec: Mapped[dict] = mapped_column(Json)
    status: Mapped[str] = mapped_column(String(16), index=True)
    reason: Mapped[str | None] = mapped_column(String(32))
    verdict: Mapped[str | None] = mapped_column(String(24))
    detail: Mapped[str] = mapped_column(Text, default="")
    attempts: Mapped[int] = mapped_column(Integer, default=0)
    passed: Mapped[bool | None] = mapped_column(Boolean)
    drift_deg: Mapped[float | None] = mapped_column(Float)
    drift_mm: Mapped[float | None] = mapped_column(Float)
    min_clearance: Mapped[float | None] = mapped_column(Float)
    wall_time: Mapped[float | None] = mapped_column(Float)
    worker: Mapped[str] = mapped_column(String(255), default="")
    recording: Mapped[str | None] = mapped_column(Text)
    summary: Mapped[dict | None] = mapped_column(Json)
    updated: Mapped[dt.datetime] = mapped_column(UTC())
