"""Sweeps in the database, and carrying one out: store the sweep and every run's concrete spec
and seed first, then the runs on Ray (services.sweep.executor), each change stored as it
happens, then the report. `flyalong sweep` and POST /sweeps both go through `conduct`.

Each run is also a mission (origin "sweep", id = run's mission id): stored when the run is
dispatched, its events and summary recorded when it ends (and, live, by the follower when a
bus carries them: the same event is stored once).
"""

from __future__ import annotations

import json
import os
import threading
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from sqlalchemy import or_, select

from services.messages import MissionEvent, MissionSpec, MissionSummary, SweepReport, SweepRun, SweepSpec
from services.sweep import expand, new_sweep_id
from services.sweep.executor import Options, execute_runs, within_spec
from services.sweep.report import build, write

from .models import Sweep as SweepRow
from .models import SweepRun as RunRow
from .store import Store, decode_cursor, encode_cursor, now

RUN_FIELDS = ("status", "reason", "verdict", "detail", "attempts", "passed", "drift_deg", "drift_mm",
              "min_clearance", "wall_time", "worker", "recording")
RERUN = ("pending", "running", "error")  # not executed to their end: what --rerun-failed runs again


class SweepConflict(Exception):
    """The sweep id is taken."""


def _json(model) -> dict:
    return json.loads(model.model_dump_json())


def to_run(row: RunRow) -> SweepRun:
    # The coverage metric is read from the stored summary (no column of its own).
    summary = MissionSummary.model_validate(row.summary) if row.summary else None
    return SweepRun(
        sweep_id=row.sweep_id, index=row.idx, mission_id=row.mission_id, seed=row.seed,
        values=row.dispersed, spec=MissionSpec.model_validate(row.spec), status=row.status,  # type: ignore[arg-type]
        reason=row.reason, verdict=row.verdict, detail=row.detail,  # type: ignore[arg-type]
        attempts=row.attempts, passed=row.passed, drift_deg=row.drift_deg, drift_mm=row.drift_mm,
        min_clearance=row.min_clearance, wall_time=row.wall_time, worker=row.worker,
        recording=row.recording, summary=summary, within_spec_percent=within_spec(summary))


@dataclass
class SweepBook:
    """The sweeps' side of the database (the tables of models.Sweep and models.SweepRun)."""

    store: Store

    def create(self, sweep_id: str, spec: SweepSpec, base: MissionSpec, runs: list[SweepRun],
               out_dir: Path) -> SweepRow:
        t = now()
        with self.store.writing() as s:
            if s.get(SweepRow, sweep_id) is not None:
                raise SweepConflict(sweep_id)
            row = SweepRow(id=sweep_id, created=t, updated=t, status="pending",
                           description=spec.description, seed=spec.seed, runs=len(runs),
                           spec=_json(spec), base=_json(base), out_dir=str(out_dir), report=None)
            s.add(row)
            s.flush()  # the sweep before its runs (their foreign key)
            for r in runs:
                s.add(RunRow(sweep_id=sweep_id, idx=r.index, mission_id=r.mission_id, seed=r.seed,
                             dispersed=r.values, spec=_json(r.spec), status=r.status, reason=None,
                             verdict=None, detail="", attempts=0, passed=None, worker="", updated=t))
        return row

    def get(self, sweep_id: str) -> SweepRow | None:
        with self.store.reading() as s:
            return s.get(SweepRow, sweep_id)

    def runs(self, sweep_id: str) -> list[SweepRun]:
        with self.store.reading() as s:
            rows = s.scalars(select(RunRow).where(RunRow.sweep_id == sweep_id).order_by(RunRow.idx))
            return [to_run(r) for r in rows]

    def page(self, limit: int, cursor: str | None = None) -> tuple[list[SweepRow], str | None]:
        q = select(SweepRow)
        if cursor is not None:
            created, sid = decode_cursor(cursor)
            q = q.where(or_(SweepRow.created < created, (SweepRow.created == created) & (SweepRow.id < sid)))
        q = q.order_by(SweepRow.created.desc(), SweepRow.id.desc()).limit(limit + 1)
        with self.store.reading() as s:
            rows = list(s.scalars(q))
        more = len(rows) > limit
        rows = rows[:limit]
        return rows, encode_cursor(rows[-1].created, rows[-1].id) if more and rows else None

    def set_status(self, sweep_id: str, status: str, report: SweepReport | None = None) -> None:
        with self.store.writing() as s:
            row = s.get(SweepRow, sweep_id)
            if row is None:
                return
            row.status, row.updated = status, now()
            if report is not None:
                row.report = _json(report)

    def update_run(self, run: SweepRun, events: list[MissionEvent]) -> None:
        """Store the run as it is now; when it is dispatched its mission is stored too, and
        when it ends the mission's events and summary (heard from the bus or not)."""
        with self.store.writing() as s:
            row = s.get(RunRow, (run.sweep_id, run.index))
            if row is None:
                return
            for name in RUN_FIELDS:
                setattr(row, name, getattr(run, name))
            row.summary = _json(run.summary) if run.summary is not None else None
            row.updated = now()
        if run.status == "running":  # (run again, --rerun-failed: the ended row starts over)
            self.store.record_spec(run.spec, origin="sweep")
        for e in events:
            self.store.record_event(e)
        if run.summary is not None:
            self.store.record_summary(run.summary)
        if run.recording is not None:
            path = Path(run.recording)
            if path.is_file():
                self.store.set_artifact(run.mission_id, "recording", str(path), "application/x-mcap",
                                        path.stat().st_size)
                csv = path.with_suffix(".csv")
                if csv.is_file():
                    self.store.set_artifact(run.mission_id, "states.csv", str(csv), "text/csv",
                                            csv.stat().st_size)


def plan_sweep(spec: SweepSpec, base_doc: dict, sweep_id: str | None = None) -> tuple[str, list[SweepRun]]:
    """The sweep's id and runs (not stored). Raises services.sweep.SweepError."""
    from services.sweep import apply_overrides

    sweep_id = sweep_id or new_sweep_id(spec.id)
    apply_overrides(spec, base_doc)  # the base's own errors first, named `mission.<field>`
    return sweep_id, expand(spec, base_doc, sweep_id)


def sweep_dir(recordings: Path, sweep_id: str) -> Path:
    """Where a sweep's recordings and report go: beside the recorder's, in their own folder."""
    return recordings / "sweeps" / sweep_id


def conduct(book: SweepBook, sweep_id: str, only: list[int] | None = None, publish: bool = True,
            workers: int | None = None, on_change: Callable[[SweepRun], None] = lambda _run: None,
            timeout: float | None = None) -> SweepReport:
    """Carry out a stored sweep (or only the runs `only`; `timeout` instead of the sweep's),
    store every change, then write and store its report over all its runs."""
    row = book.get(sweep_id)
    if row is None:
        raise LookupError(f"no sweep {sweep_id!r}")
    spec = SweepSpec.model_validate(row.spec)
    runs = [r for r in book.runs(sweep_id) if only is None or r.index in only]
    out_dir = Path(row.out_dir)
    options = Options(out_dir=out_dir, retries=spec.retries, timeout=timeout or spec.timeout,
                      publish=publish, workers=workers, pass_requires=tuple(spec.pass_requires),
                      record=spec.record)

    def changed(run: SweepRun, events: list[MissionEvent]) -> None:
        book.update_run(run, events)
        on_change(run)

    book.set_status(sweep_id, "running")
    try:
        execute_runs(runs, options, changed)
    except BaseException:
        book.set_status(sweep_id, "interrupted")
        raise
    every = book.runs(sweep_id)
    report = write(build(sweep_id, every, spec.dispersions, spec.pass_requires, spec.record), every,
                   out_dir)
    book.set_status(sweep_id, "done", report)
    return report


@dataclass
class Launcher:
    """The API's sweeps: each carried out on a thread of its own (Ray does the work)."""

    book: SweepBook
    recordings: Path
    publish: bool = True
    log: Callable[[str], None] = lambda _text: None

    def __post_init__(self) -> None:
        self.threads: dict[str, threading.Thread] = {}
        self.driver: threading.Thread | None = None
        self.ready, self.closing = threading.Event(), threading.Event()
        # Ray's driver otherwise installs absl's failure signal handler, which takes SIGTERM
        # from the API's own handler and kills the process at once: `flyalong up` stopping
        # then left the API's local Ray instance (gcs, raylet) running. Read when ray is
        # first imported, which here is on the driver thread, after this.
        os.environ.setdefault("RAY_DISABLE_FAILURE_SIGNAL_HANDLER", "1")

    def _drive(self) -> None:
        """Ray's driver, on a thread that lives as long as the API: ray.shutdown() on another
        thread than ray.init()'s, once that one has ended, takes 5 s more (the core worker's
        teardown), as long as `flyalong up` waits for a service to stop before it kills it,
        which then leaves the local Ray instance's processes running."""
        from services.sweep.executor import ensure_ray

        try:
            ensure_ray()
        except Exception as err:  # noqa: BLE001 - the sweep's own ensure_ray raises it again
            self.log(f"cannot start Ray: {err!r}")
        finally:
            self.ready.set()
        self.closing.wait()
        import ray

        if ray.is_initialized():
            ray.shutdown()

    def start(self, sweep_id: str, only: list[int] | None = None) -> None:
        if self.driver is None:
            self.driver = threading.Thread(target=self._drive, name="ray-driver", daemon=True)
            self.driver.start()

        def go() -> None:
            self.ready.wait()
            try:
                report = conduct(self.book, sweep_id, only, self.publish)
                self.log(f"sweep {sweep_id}: pass rate {report.pass_rate:.1%} "
                         f"({report.passed}/{report.runs})")
            except Exception as err:  # noqa: BLE001 - stored as interrupted; the API goes on
                self.log(f"sweep {sweep_id}: {err!r}")

        t = threading.Thread(target=go, name=f"sweep-{sweep_id}", daemon=True)
        self.threads[sweep_id] = t
        t.start()

    def close(self) -> None:
        """At the API's end: its Ray driver goes (a local Ray instance it started with it)."""
        self.closing.set()
        if self.driver is not None:
            self.driver.join(timeout=4.0)

    def busy(self, sweep_id: str) -> bool:
        t = self.threads.get(sweep_id)
        return t is not None and t.is_alive()


