"""`flyalong simulate`: the whole mission in one process, no bus (the library path).

The same cores the services run: plan, free-floating simulation, the text log, the summary.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

from pydantic import BaseModel

from services.bus.session import instance_name
from services.kinematics import Simulation
from services.messages import Failure, MissionEvent, MissionSpec, MissionSummary, Plan, RobotState
from services.planner import PlanningError, build_plan, initial_base, initial_joints
from services.recorder import TextLog
from services.robot import Robot, RobotModelError, load_robot

from .trace import Trace

StateSink = Callable[[RobotState], None]
# Sees every message of the mission as the bus would carry it: (topic, message), topic one of
# spec, plan, state, clearance, events, summary (services.bus.keys.TOPICS).
Observer = Callable[[str, BaseModel], None]
SERVICE = "simulate"


@dataclass
class MissionResult:
    spec: MissionSpec
    plan: Plan | None
    summary: MissionSummary
    trace: Trace | None


def failed_summary(mission_id: str, reason: str, detail: str, t: float = 0.0) -> MissionSummary:
    """The summary of a mission that ended before it could move (it is recorded all the same)."""
    return MissionSummary(
        mission_id=mission_id, verdict="failed",
        failure=Failure(reason=reason, time=t, detail=detail),  # type: ignore[arg-type]
        duration=t, steps=0, states=0, max_err_pos=0.0, max_err_rot_deg=0.0,
        base_translation=0.0, base_rotation_deg=0.0, base_rpy_change_deg=[0.0, 0.0, 0.0],
        circles=[], joint_ranges=[], max_momentum=0.0, max_com_drift=0.0, min_sigma=0.0,
        rate_limited_steps=0, wall_time=0.0, steps_per_second=0.0,
    )


def prepare(spec: MissionSpec) -> tuple[Robot, Plan]:
    """Load the robot and plan the mission; raises PlanningError (with a failure reason)."""
    try:
        robot = load_robot(spec.robot, spec.ee_frame)
    except RobotModelError as err:
        raise PlanningError("invalid", f"robot: {err}") from None
    return robot, build_plan(spec, robot)


def simulation_for(spec: MissionSpec, robot: Robot, plan: Plan) -> Simulation:
    return Simulation(robot, plan, spec.control, initial_base(spec), initial_joints(spec, robot),
                      spec.state_rate_hz)


def _event(spec: MissionSpec, kind: str, **kw) -> MissionEvent:
    return MissionEvent(mission_id=spec.id, kind=kind, service=f"{SERVICE}/{instance_name()}",  # type: ignore[arg-type]
                        wall_time=time.time(), **kw)


def run_mission(spec: MissionSpec, sinks: Iterable[StateSink] = (),
                progress: Callable[[float, float], None] | None = None,
                observers: Iterable[Observer] = ()) -> MissionResult:
    """Plan and simulate; every state goes to each sink, every message (as on the bus) to each
    observer. Never raises for a mission that cannot be done: the summary says why."""
    observers = list(observers)

    def emit(topic: str, message: BaseModel) -> None:
        for ob in observers:
            ob(topic, message)

    emit("spec", spec)
    try:
        robot, plan = prepare(spec)
    except PlanningError as err:
        emit("events", _event(spec, "failed", reason=err.reason, detail=err.detail))
        return MissionResult(spec, None, failed_summary(spec.id, err.reason, err.detail), None)
    emit("events", _event(spec, "accepted"))
    emit("plan", plan)
    emit("events", _event(spec, "planned"))
    checker = clearance_checker(spec, robot)
    sim = simulation_for(spec, robot, plan)
    trace = Trace(robot.joint_names)
    sinks = [trace.add, *sinks]
    last_report = 0.0
    emit("events", _event(spec, "running", sim_time=0.0))
    for state in sim.states():
        for sink in sinks:
            sink(state)
        emit("state", state)
        if checker is not None:
            clearance = checker.check(state)
            trace.add_clearance(clearance)
            emit("clearance", clearance)
        if progress is not None and (state.t - last_report >= 0.5 or state.t >= plan.duration):
            progress(state.t, plan.duration)
            last_report = state.t
    summary = sim.summary()
    if checker is not None:
        summary = summary.model_copy(update={"collision": checker.summary()})
    emit("summary", summary)
    if summary.failure is None:
        emit("events", _event(spec, "completed", sim_time=summary.duration))
    else:
        f = summary.failure
        emit("events", _event(spec, "failed", reason=f.reason, sim_time=f.time, detail=f.detail))
    return MissionResult(spec, plan, summary, trace)


def clearance_checker(spec: MissionSpec, robot: Robot):
    """The mission's collision checker (services.collision.checker_for)."""
    from services.collision import checker_for

    return checker_for(spec, robot)


def simulate_to(spec: MissionSpec, out: Path, plots: bool = True,
                progress: Callable[[float, float], None] | None = None) -> MissionResult:
    """Run a mission and write its results into `out`: states.csv (appended), plan.json,
    summary.json and the plots."""
    out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    log: TextLog | None = None
    sinks: list[StateSink] = []
    try:
        robot = load_robot(spec.robot, spec.ee_frame)
        log = TextLog(out / "states.csv", robot.n)
        sinks.append(log.add)
    except RobotModelError:
        pass  # run_mission reports it as the mission's failure
    from services.recorder import open_recording

    recording = open_recording(out / f"{spec.id}.mcap")
    try:
        result = run_mission(spec, sinks, progress, observers=[recording])
    finally:
        recording.close()
    if log is not None:
        log.flush()
    if result.plan is not None:
        (out / "plan.json").write_text(result.plan.model_dump_json(indent=1))
    summary = result.summary
    if summary.wall_time == 0.0 and summary.verdict == "failed":
        summary = summary.model_copy(update={"wall_time": time.perf_counter() - started})
        result.summary = summary
    (out / "summary.json").write_text(summary.model_dump_json(indent=2))
    if plots and result.plan is not None and result.trace is not None and result.trace.t:
        from .plots import write_plots

        write_plots(result.trace, result.plan, summary, out)
    return result


def describe(summary: MissionSummary) -> list[str]:
    """A few lines a person reads at the end of a run."""
    lines = []
    if summary.failure:
        f = summary.failure
        lines.append(f"FAILED ({f.reason}) at t={f.time:.3f} s: {f.detail}")
    else:
        lines.append(f"completed: {summary.duration:.2f} s simulated, {summary.steps} steps, "
                     f"{summary.states} states")
    lines.append(f"tracking error max {summary.max_err_pos * 1e3:.4g} mm, "
                 f"{summary.max_err_rot_deg:.4g} deg")
    for c in summary.circles:
        lines.append(f"closed circle {c.t_start:.1f}-{c.t_end:.1f} s: probe back within "
                     f"{c.ee_return_error * 1e3:.3g} mm, base turned {c.base_rotation_deg:.3f} deg "
                     f"and moved {c.base_translation * 1e3:.2f} mm (non-holonomic drift)")
    lines.append(f"base over the mission: {summary.base_rotation_deg:.3f} deg, "
                 f"{summary.base_translation * 1e3:.2f} mm; CoM drift {summary.max_com_drift:.2g} m, "
                 f"|momentum| <= {summary.max_momentum:.2g}")
    c = summary.collision
    if c is not None:
        where = f"{c.min_pair[0]} / {c.min_pair[1]} at t={c.min_time:.2f} s"
        first = (f"; first {c.verdict} at t={c.first_time:.3f} s ({c.first_pair[0]} / {c.first_pair[1]})"
                 if c.first_time is not None and c.first_pair is not None else "")
        lines.append(f"collision verdict: {c.verdict.upper()}, closest {c.min_distance * 1e3:.1f} mm "
                     f"({where}), margin {c.safety_clearance * 1e3:.0f} mm{first}")
    if summary.steps and math.isfinite(summary.steps_per_second):
        lines.append(f"{summary.steps_per_second:,.0f} control steps/s ({summary.wall_time:.2f} s)")
    return lines
