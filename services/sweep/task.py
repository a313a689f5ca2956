"""What one Ray task does: fly one run with the in-process pipeline (the cores of `flyalong
simulate`), write its recording and text log where the sweep's `record` asks for them, and put
its messages on the bus when one is there, so the dashboard, the API and the viewer see the
run as a mission (a run flown unrecorded publishes its spec, plan, events, verdict and summary:
it builds no states to publish).

On the bus the run's spec and plan go to the replay keys (`<prefix>/replays/<id>/...`, where no
planner or kinematics acts on them: the run is not flown twice) and everything else to the
mission's own keys (events, states, clearances, verdict, summary), as a live mission's do.
"""

from __future__ import annotations

import atexit
import time
from pathlib import Path

from pydantic import BaseModel

from services.messages import MissionEvent, MissionSpec, RobotState, instance_name
from services.settings import Settings
from services.simulate import run_mission

ASIDE = ("spec", "plan")  # on the replay keys: viewers read them, no service acts on them
BUS_RETRY = 30.0  # s before a worker that found no bus looks again
_bus_state: dict[str, object] = {"bus": None, "checked": -1e9}


def _worker_bus():
    """This worker process's bus session, opened once and kept (tasks come one after another),
    or None when no Flyalong service answers on the bus."""
    bus = _bus_state["bus"]
    if bus is not None:
        return bus
    now = time.monotonic()
    if now - float(_bus_state["checked"]) < BUS_RETRY:  # type: ignore[arg-type]
        return None
    _bus_state["checked"] = now
    from services.bus import Bus, BusUnreachable

    try:
        bus = Bus(open_timeout=Settings.from_env().SWEEP_BUS_TIMEOUT)
    except (BusUnreachable, Exception):  # noqa: BLE001 - no bus is a normal case for a sweep
        return None
    # A peer session opens whether or not anyone is there: publish only where a service
    # listens (the liveliness answer also means the routes to it are up).
    if not bus.alive(timeout=1.5):
        bus.close()
        return None
    _bus_state["bus"] = bus
    atexit.register(bus.close)
    return bus


class BusObserver:
    """One run's messages onto the bus (a verdict carries no mission id: the run's is used)."""

    def __init__(self, bus, mission_id: str) -> None:
        self.bus = bus
        self.mission_id = mission_id
        self.failed = False

    def __call__(self, topic: str, message: BaseModel) -> None:
        if self.failed:
            return
        keys = self.bus.keys
        key = keys.replay(self.mission_id, topic) if topic in ASIDE else keys.mission(self.mission_id, topic)
        try:
            self.bus.put(key, message)
        except Exception:  # noqa: BLE001 - the bus is for watching: the run and its recording go on
            self.failed = True


# A run's coverage when the sweep does not require it: computing it costs more than the rest
# of the run (docs/decisions/0047).
COVERAGE_NOT_ASKED = "the sweep's pass_requires does not ask for it"


def execute(spec_json: str, out_dir: str, publish: bool = True, record: str = "failed",
            pass_requires: tuple[str, ...] = ("safe",)) -> dict:
    """Fly one run; returns its summary, the events it emitted, where its recording is (None:
    not recorded) and which worker ran it (all as JSON text: nothing Ray would have to pickle).

    `record` (SweepSpec.record): `all` flies the run with its recording and text log; `none`
    flies it for its outcome alone (no state or clearance built: run_mission's streams=False);
    `failed` flies it so, and a run that did not pass (`pass_requires`) again with its
    recording (the flight is deterministic: the same floats, the same summary). The coverage
    is computed only when `pass_requires` names `covered`."""
    from .executor import passes

    started = time.perf_counter()
    spec = MissionSpec.model_validate_json(spec_json)
    out = Path(out_dir)
    skip_coverage = "" if "covered" in pass_requires else COVERAGE_NOT_ASKED
    events: list[MissionEvent] = []

    def keep_events(topic: str, message: BaseModel) -> None:
        if topic == "events":
            events.append(message)  # type: ignore[arg-type]

    observers: list = [keep_events]
    bus = _worker_bus() if publish else None
    if bus is not None:
        observers.append(BusObserver(bus, spec.id))
    recording: Path | None = None
    if record == "all":
        result, recording = _recorded(spec, out, observers, skip_coverage)
    else:
        result = run_mission(spec, observers=observers, streams=False, skip_coverage=skip_coverage)
        if record == "failed" and not passes(result.summary, pass_requires):
            # Off the bus: it heard the run once. The recorded flight's summary is the run's
            # (the one its recording holds); its events are the first flight's, as published.
            result, recording = _recorded(spec, out, [], skip_coverage)
    return {"summary": result.summary.model_dump_json(),
            "events": [e.model_dump_json() for e in events],
            "recording": str(recording) if recording is not None else None,
            "worker": instance_name(), "published": bus is not None,
            "wall_time": time.perf_counter() - started}


def _recorded(spec: MissionSpec, out: Path, observers: list, skip_coverage: str):
    """The run flown with its recording (`<id>.mcap`) and text log (`<id>.csv`) in `out`."""
    from services.recorder import TextLog, open_recording

    out.mkdir(parents=True, exist_ok=True)
    recording = open_recording(out / f"{spec.id}.mcap")
    log: TextLog | None = None

    def text_log(state: RobotState) -> None:
        nonlocal log
        if log is None:
            log = TextLog(out / f"{spec.id}.csv", len(state.q), wheels=len(state.wheels))
        log.add(state)

    try:
        result = run_mission(spec, [text_log], observers=[recording, *observers],
                             skip_coverage=skip_coverage)
    finally:
        recording.close()
        if log is not None:
            log.flush()
    return result, recording.path
