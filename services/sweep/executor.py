"""Runs on Ray: each run one task, at most one per CPU of the cluster in flight, with a
per-attempt timeout and retries; every change of a run goes to `on_change` as it happens
(the caller stores it), so an interrupted sweep leaves its state behind.

Retries are ours, not Ray's `max_retries`: a timeout (Ray has no task timeout; the task is
cancelled with `ray.cancel(force=True)`), an exception and a dead worker are all one more
attempt, and the attempt count is stored with the run.
"""

from __future__ import annotations

import logging
import os
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from services.messages import MissionEvent, MissionSummary, SweepRun, instance_name, mission_event

Change = Callable[[SweepRun, list[MissionEvent]], None]
_starting = threading.Lock()  # two sweeps of the API starting Ray at once: one starts it


@dataclass(frozen=True)
class Options:
    out_dir: Path  # where the runs' recordings go
    retries: int = 1
    timeout: float = 600.0  # s per attempt, from its dispatch
    publish: bool = True  # on the bus, when one answers
    workers: int | None = None  # CPUs of a local Ray instance (None: all); ignored with RAY_ADDRESS
    pass_requires: tuple[str, ...] = ("safe",)  # SweepSpec.pass_requires
    record: str = "failed"  # SweepSpec.record: whose recordings are written
    address: str | None = None  # a Ray cluster to join instead of RAY_ADDRESS (the library's sweep)


def ensure_ray(workers: int | None = None, address: str | None = None) -> str:
    """Ray, started here (a local instance) or joined (`address`, else RAY_ADDRESS); where it
    runs."""
    import ray

    with _starting:
        address = address or os.environ.get("RAY_ADDRESS") or None
        if ray.is_initialized():
            return address or "local"
        quiet = {"include_dashboard": False, "log_to_driver": False, "logging_level": logging.WARNING,
                 "configure_logging": True}
        if address:
            ray.init(address=address, **quiet)
        else:
            # "local": a new instance of our own, never one that another program started here.
            ray.init(address="local", num_cpus=workers or os.cpu_count() or 1, **quiet)
        return address or "local"


def passes(s: MissionSummary, requires: tuple[str, ...] = ("safe",)) -> bool:
    """The sweep's pass rule: the mission completed, and is safe and covered as `requires`
    says (SweepSpec.pass_requires)."""
    met = {"safe": s.verdict == "safe",
           "covered": s.coverage is not None and s.coverage.verdict == "covered"}
    return s.status == "completed" and all(met[r] for r in requires)


def within_spec(s: MissionSummary | None) -> float | None:
    """The run's coverage metric: % of its region looked at within spec (None: not computed)."""
    c = s.coverage if s is not None else None
    return c.within_spec_percent if c is not None and c.verdict != "unchecked" else None


def outcome(run: SweepRun, result: dict, requires: tuple[str, ...] = ("safe",)
            ) -> tuple[SweepRun, list[MissionEvent]]:
    """The run as the task left it: the mission's status and verdict, whether it passed, and
    what the report needs from its summary."""
    s = MissionSummary.model_validate_json(result["summary"])
    circle = s.circles[0] if s.circles else None
    update = {
        "status": s.status, "verdict": s.verdict,
        "reason": s.failure.reason if s.failure is not None else None,
        "detail": s.failure.detail if s.failure is not None else "",
        "passed": passes(s, requires), "within_spec_percent": within_spec(s),
        "drift_deg": circle.base_rotation_deg if circle is not None else None,
        "drift_mm": circle.base_translation * 1e3 if circle is not None else None,
        "min_clearance": s.collision.min_distance, "wall_time": result["wall_time"],
        "worker": result["worker"], "recording": result["recording"], "summary": s,
    }
    events = [MissionEvent.model_validate_json(e) for e in result["events"]]
    return run.model_copy(update=update), events


def execute_runs(runs: list[SweepRun], options: Options, on_change: Change,
                 clock: Callable[[], float] = time.monotonic) -> list[SweepRun]:
    """Run every run on Ray; returns them as they ended (`completed`, `failed`, `cancelled`:
    the mission's outcome; `error`: not executed to its end after 1 + retries attempts)."""
    import ray
    from ray.exceptions import RayError

    from .task import execute

    ensure_ray(options.workers, options.address)
    remote = ray.remote(num_cpus=1, max_retries=0)(execute)
    out_dir = str(options.out_dir.resolve())
    todo = deque(runs)
    flying: dict = {}  # ObjectRef -> (run, dispatched at)
    done: dict[int, SweepRun] = {}

    def change(run: SweepRun, events: list[MissionEvent] | None = None) -> SweepRun:
        on_change(run, events or [])
        return run

    def not_executed(run: SweepRun, reason: str, detail: str) -> SweepRun:
        """The run ends `error`, and its mission ends too (it is never left running): failed
        (internal) with the reason in its detail, or cancelled when the sweep was interrupted."""
        ended = run.model_copy(update={"status": "error", "reason": reason, "passed": False,
                                       "detail": detail})
        kind = "cancelled" if reason == "interrupted" else "failed"
        e = mission_event(run.mission_id, kind, f"sweep/{instance_name()}",
                          reason="cancelled" if kind == "cancelled" else "internal",
                          detail=f"sweep run not executed ({reason}): {detail}", verdict="unchecked")
        return change(ended, [e])

    def attempt_failed(run: SweepRun, reason: str, why: str) -> None:
        if run.attempts <= options.retries:
            todo.append(change(run.model_copy(update={"status": "pending", "detail": why})))
        else:
            done[run.index] = not_executed(run, reason, f"{why} (attempt {run.attempts} of "
                                                        f"{options.retries + 1})")

    slots, slots_read = 1, -1e9
    try:
        while todo or flying:
            if clock() - slots_read > 2.0:  # workers may join (or leave) a cluster meanwhile
                slots = max(1, int(ray.cluster_resources().get("CPU", 1)))
                slots_read = clock()
            while todo and len(flying) < slots:
                run = todo.popleft()
                run = change(run.model_copy(update={"status": "running", "attempts": run.attempts + 1}))
                ref = remote.remote(run.spec.model_dump_json(), out_dir, options.publish,
                                    options.record, options.pass_requires)
                flying[ref] = (run, clock())
            # Waited no longer than the first deadline: a run ready when the wait returns
            # then ended within its timeout, and one past its deadline is cut off, not taken
            # as done because it happened to finish before the next look.
            first_due = min(t0 for _run, t0 in flying.values()) + options.timeout
            ray.wait(list(flying), num_returns=1, timeout=min(0.25, max(0.0, first_due - clock())))
            ready, _ = ray.wait(list(flying), num_returns=len(flying), timeout=0)  # all done by now
            for ref in ready:
                run, _t0 = flying.pop(ref)
                try:
                    result = ray.get(ref)
                except RayError as err:  # the task raised, or its worker died
                    attempt_failed(run, "internal", f"{type(err).__name__}: {_first_line(err)}")
                    continue
                ended, events = outcome(run, result, options.pass_requires)
                done[run.index] = change(ended, events)
            now = clock()
            for ref, (run, t0) in list(flying.items()):
                if now - t0 > options.timeout:
                    ray.cancel(ref, force=True)
                    del flying[ref]
                    attempt_failed(run, "timeout", f"timed out after {options.timeout:g} s")
    except BaseException:  # Ctrl-C, or the API stopping: what flies is cancelled, and said so
        for ref, (run, _t0) in flying.items():
            ray.cancel(ref, force=True)
            done[run.index] = not_executed(run, "interrupted",
                                           "the sweep was interrupted while this run flew")
        raise
    return [done[r.index] for r in runs if r.index in done]


def _first_line(err: BaseException) -> str:
    text = str(err).strip().splitlines()
    # A task's exception comes wrapped: its last line says what it was.
    return (text[-1] if text else repr(err))[:500]
