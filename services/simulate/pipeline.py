"""`flyalong simulate`: the whole mission in one process, no bus (the library path).

The same cores the services run, in the same order, and the same messages: plan
(services.planner), the collision check as the flight's gate (services.collision), the flight
and its outcome (services.kinematics), the recording and the text log (services.recorder).

Where nothing asks for the RobotStates themselves (no state sink; every observer takes bytes,
`LineObserver`) and the compiled loop flies, the states and Clearances go as the services pass
them on the bus: each state's line and numbers written by the loop, each Clearance's line by
the compiled check, into the recording as they are (`fly_lines`); no message object is built
per state (docs/decisions/0048). The same messages, byte for byte, as the objects' path.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np
from pydantic import BaseModel

from services.coverage import CoverageTracker
from services.kinematics import Simulation, exit_code, fly, outcome_event, running_event, unchecked
from services.messages import (
    Clearance,
    CollisionSummary,
    CoverageSummary,
    Failure,
    MissionSpec,
    MissionSummary,
    Plan,
    RobotState,
    failure_of,
    instance_name,
)
from services.planner import accepted_event, failed_event, plan_mission, planned_event
from services.robot import Robot

if TYPE_CHECKING:
    from services.collision import ClearanceChecker

from .trace import Trace

StateSink = Callable[[RobotState], None]
# Sees every message of the mission as the bus would carry it: (topic, message), topic one of
# services.messages.TOPICS.
Observer = Callable[[str, BaseModel], None]
SERVICE = "simulate"


@runtime_checkable
class LineObserver(Protocol):
    """An observer that also takes a message as the bus carries it (its JSON bytes): the
    recording (services.recorder.open_recording)."""

    def __call__(self, topic: str, message: BaseModel) -> None: ...

    def write(self, topic: str, payload: bytes) -> None: ...


@dataclass
class MissionResult:
    spec: MissionSpec
    plan: Plan | None
    summary: MissionSummary
    trace: Trace | None
    written: list[str] = field(default_factory=list)  # the files simulate_to wrote, in order
    coverage: CoverageTracker | None = None  # the looks per surface sample, if it asked

    @property
    def exit_code(self) -> int:
        """The exit code of `flyalong simulate` (and `submit`) for this outcome."""
        failure = self.summary.failure
        if self.summary.status == "failed" and failure is not None and failure.reason == "invalid":
            return 2  # a bad mission file, whichever field
        return exit_code(self.summary.status, self.summary.verdict)


def failed_summary(mission_id: str, reason: str, detail: str, safety_clearance: float,
                   t: float = 0.0) -> MissionSummary:
    """The summary of a mission that ended before it could move (it is recorded all the same)."""
    return MissionSummary(
        mission_id=mission_id, status="failed", verdict="unchecked",
        failure=Failure(reason=reason, time=t, detail=detail),  # type: ignore[arg-type]
        duration=t, steps=0, states=0, max_err_pos=0.0, max_err_rot_deg=0.0,
        base_translation=0.0, base_rotation_deg=0.0, base_rpy_change_deg=[0.0, 0.0, 0.0],
        circles=[], joint_ranges=[], max_momentum=0.0, max_com_drift=0.0, min_sigma=0.0,
        rate_limited_steps=0, wall_time=0.0, steps_per_second=0.0,
        collision=unchecked(safety_clearance, "the mission did not fly"),
    )


def clearance_checker(spec: MissionSpec | Plan, robot: Robot):
    """(the mission's collision checker or None, why not): services.collision.checker_for (a
    plan's checker accumulates its coverage too)."""
    from services.collision import MissionCollisionError, checker_for, nothing_to_check

    try:
        checker = checker_for(spec, robot)
    except MissionCollisionError as err:
        return None, f"the collision world could not be built: {err}"
    return checker, "" if checker is not None else nothing_to_check(robot)


def run_mission(spec: MissionSpec, sinks: Iterable[StateSink] = (),
                progress: Callable[[float, float], None] | None = None,
                observers: Iterable[Observer] = (), streams: bool = True,
                skip_coverage: str = "") -> MissionResult:
    """Plan and fly; every state goes to each sink, every message (as on the bus) to each
    observer. Never raises for a mission that cannot be done: the summary says why.

    `streams=False` flies for the outcome alone (a sweep's run that nobody records): no
    RobotState or Clearance is built, and the observers get the spec, the plan, the events,
    the verdict and the summary, the same as with the streams (tests/unit/sweep; a coverage's
    looks all at the end). A non-empty
    `skip_coverage` says why the mission's coverage is not computed: its summary's coverage
    reads `unchecked`, "not computed: <why>"."""
    observers, sinks = list(observers), list(sinks)
    if not streams and (sinks or progress is not None):
        raise ValueError("run_mission: sinks and progress take the states; streams=False has none")
    me = f"{SERVICE}/{instance_name()}"

    def emit(topic: str, message: BaseModel) -> None:
        for ob in observers:
            ob(topic, message)

    emit("spec", spec)
    try:
        robot, plan = plan_mission(spec)
    except Exception as err:  # noqa: BLE001 - failure_of says internal for a bug, and it is recorded
        emit("events", failed_event(spec.id, err, me))
        reason, detail = failure_of(err)
        summary = failed_summary(spec.id, reason, detail, spec.safety_clearance)
        if spec.coverage is not None:
            summary = summary.model_copy(update={"coverage": CoverageSummary(
                verdict="unchecked", required=spec.coverage.required,
                detail="not computed: the mission did not fly")})
        return MissionResult(spec, None, summary, None)
    emit("events", accepted_event(spec.id, me))
    emit("plan", plan)
    emit("events", planned_event(plan, me))
    checker, why_unchecked = clearance_checker(
        plan.model_copy(update={"coverage": None}) if skip_coverage else plan, robot)
    if checker is None:
        emit("verdict", unchecked(spec.safety_clearance, why_unchecked))
    sim = Simulation(plan, robot)
    if not streams:
        emit("events", running_event(plan, me))
        contact = _fly_unwatched(sim, checker)
        return _outcome(spec, sim, checker, why_unchecked, contact, emit, me, skip_coverage, None)
    trace = Trace(robot.joint_names)
    sinks = [trace.add, *sinks]
    last_report = -1.0

    def out(state: RobotState) -> None:
        nonlocal last_report
        for sink in sinks:
            sink(state)
        emit("state", state)
        if progress is not None and (state.t - last_report >= 0.5 or state.t >= plan.duration):
            progress(state.t, plan.duration)
            last_report = state.t

    def gate(state: RobotState) -> Clearance | None:
        assert checker is not None
        clearance = checker.check(state)
        trace.add_clearance(clearance)
        emit("clearance", clearance)
        for looks in checker.take_coverage():
            emit("coverage", looks)
        return clearance

    emit("events", running_event(plan, me))
    if not sinks[1:] and sim.core == "native" and plan.target_motion is None and \
            all(isinstance(ob, LineObserver) for ob in observers):
        contact = fly_lines(sim, checker, trace, observers, emit, progress)  # type: ignore[arg-type]
    else:
        contact = fly(sim, out, gate if checker is not None else lambda _s: None)
    return _outcome(spec, sim, checker, why_unchecked, contact, emit, me, skip_coverage, trace)


def _fly_unwatched(sim: Simulation, checker) -> Clearance | None:
    """`fly` with no one taking the states: each state's configuration to the check, the
    flight stopped at the first in contact (as `fly` stops), its Clearance returned."""
    from services.collision.checker import Configuration

    configurations = sim.configurations()
    try:
        for seq, t, q in configurations:
            if checker is not None and (c := checker.contact(Configuration(seq, t, q))) is not None:
                sim.stop()
                return c
        return None
    finally:
        configurations.close()


def _outcome(spec: MissionSpec, sim: Simulation, checker, why_unchecked: str,
             contact: Clearance | None, emit: Observer, me: str, skip_coverage: str,
             trace: Trace | None) -> MissionResult:
    """The flown mission's verdict and summary, emitted, and its result."""
    collision: CollisionSummary = unchecked(spec.safety_clearance, why_unchecked)
    if checker is not None:
        collision = checker.summary() or unchecked(spec.safety_clearance, "no state was checked")
        for looks in checker.take_coverage(final=True):
            emit("coverage", looks)
        emit("verdict", collision)
    summary = sim.summary(collision, contact)
    if skip_coverage and summary.coverage is not None:
        summary = summary.model_copy(update={"coverage": summary.coverage.model_copy(
            update={"detail": f"not computed: {skip_coverage}"})})
    emit("summary", summary)
    emit("events", outcome_event(summary, me))
    return MissionResult(spec, sim.plan, summary, trace,
                         coverage=checker.coverage if checker is not None else None)


def fly_lines(sim: Simulation, checker: ClearanceChecker | None, trace: Trace,
              writers: list[LineObserver], emit: Observer,
              progress: Callable[[float, float], None] | None = None) -> Clearance | None:
    """`fly` with the states and Clearances as lines (the compiled loop's and the compiled
    check's bytes, services.kinematics.Simulation.lines and ClearanceChecker.check_line), each
    written to every writer as it comes: the state, then its Clearance and the coverage it
    made due; the flight stops at the first state in contact. The trace is filled from the
    states' numbers at the end. Returns the Clearance in contact, if the flight stopped at
    one."""
    from services.collision.checker import Configuration

    rows: list[np.ndarray] = []
    layout: dict[str, slice] = {}
    base = qs = slice(0)
    duration, last_report = sim.plan.duration, -1.0
    contact: Clearance | None = None
    states = sim.lines(numbers=True)
    try:
        for s in states:
            v = s.numbers
            assert v is not None  # the compiled loop's
            if not layout:
                layout = sim.layout
                base = slice(layout["base_position"].start, layout["base_quaternion"].stop)
                qs = layout["q"]
            rows.append(v)
            for w in writers:
                w.write("state", s.line)
            if progress is not None and (s.t - last_report >= 0.5 or s.t >= duration):
                progress(s.t, duration)
                last_report = s.t
            if checker is None:
                continue
            c = checker.check_line(Configuration(s.seq, s.t, v[base].tolist() + v[qs].tolist()))
            trace.clearance_t.append(c.t)
            trace.clearance.append(c.min_distance)
            for w in writers:
                w.write("clearance", c.line)
            for looks in checker.take_coverage():
                emit("coverage", looks)
            if c.in_collision:
                sim.stop()
                contact = Clearance.model_validate_json(c.line)
                break
    finally:
        states.close()
        segments, segment_index = sim.plan.segments, sim.reference.segment_index
        trace.add_numbers(rows, layout, [segments[segment_index(float(v[layout["t"]][0]))].label
                                         for v in rows])
    return contact


def simulate_to(spec: MissionSpec, out: Path, plots: bool = True,
                progress: Callable[[float, float], None] | None = None,
                sinks: Iterable[StateSink] = ()) -> MissionResult:
    """Run a mission and write its results into `out`: states.csv (appended), the recording,
    plan.json, summary.json and the plots; `result.written` lists what was written. Every
    state also goes to each of `sinks`."""
    from services.recorder import open_recording

    out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    # The text log written by the recording, from each state's line as the recorder service
    # writes its own (services.recorder.recording).
    recording = open_recording(out / f"{spec.id}.mcap", text_log=out / "states.csv")
    try:
        result = run_mission(spec, sinks, progress, observers=[recording])
    finally:
        recording.close()
    written = []
    if recording.wrote_text_log():
        written.append("states.csv")
    written.append(recording.path.name)
    if result.plan is not None:
        (out / "plan.json").write_text(result.plan.model_dump_json(indent=1))
        written.append("plan.json")
    summary = result.summary
    if summary.wall_time == 0.0 and summary.status == "failed":
        summary = summary.model_copy(update={"wall_time": time.perf_counter() - started})
        result.summary = summary
    (out / "summary.json").write_text(summary.model_dump_json(indent=2))
    written.append("summary.json")
    if plots and result.plan is not None and result.trace is not None and result.trace.t:
        from .plots import write_plots

        written += [p.name for p in write_plots(result.trace, result.plan, summary, out)]
    if result.coverage is not None:
        from .coverage_files import write_coverage_csv, write_coverage_png

        written.append(write_coverage_csv(result.coverage, out / "coverage.csv").name)
        if plots:
            written.append(write_coverage_png(result.coverage, out / "coverage.png").name)
    result.written = written
    return result


def describe(summary: MissionSummary) -> list[str]:
    """The lines a person reads at the end of a mission (simulate and submit print these)."""
    lines = []
    f = summary.failure
    if summary.status == "completed":
        lines.append(f"completed: {summary.duration:.2f} s simulated, {summary.steps} steps, "
                     f"{summary.states} states")
    elif f is not None:
        lines.append(f"{summary.status.upper()} ({f.reason}) at t={f.time:.3f} s: {f.detail}")
    if summary.steps:
        lines.append(f"tracking error max {summary.max_err_pos * 1e3:.4g} mm, "
                     f"{summary.max_err_rot_deg:.4g} deg")
    for c in summary.circles:
        lines.append(f"closed circle {c.t_start:.1f}-{c.t_end:.1f} s: probe back within "
                     f"{c.ee_return_error * 1e3:.3g} mm, base turned {c.base_rotation_deg:.3f} deg "
                     f"and moved {c.base_translation * 1e3:.2f} mm (non-holonomic drift)")
    for w in summary.stows:
        lines.append(f"stow {w.t_start:.1f}-{w.t_end:.1f} s: arm at the stowed joints within "
                     f"{w.joint_error:.2g} rad, base turned {w.base_rotation_deg:.3f} deg and "
                     f"moved {w.base_translation * 1e3:.2f} mm")
    if (fly := summary.fly_in) is not None:
        lines.append(f"fly-in {fly.t0:.1f}-{fly.t0 + fly.duration:.1f} s: {len(fly.burns)} burns, "
                     f"dv {fly.delta_v * 1e3:.1f} mm/s ({fly.delta_v_axes * 1e3:.1f} over the axes), "
                     f"propellant {fly.propellant * 1e3:.1f} g; arrived within "
                     f"{fly.arrival_error * 1e3:.2f} mm and {fly.arrival_velocity_error * 1e3:.3f} "
                     f"mm/s; corridor {fly.widest_deg:.1f} of {fly.corridor_half_angle_deg:g} deg, "
                     f"closest {fly.closest_to_target:.2f} m to the target's centre"
                     + (f" (keep-out {fly.keep_out_radius:g} m)" if fly.keep_out_radius else ""))
    for ph in summary.phases:
        if ph.attitude == "off" and not ph.peak_wheel_speed:
            continue  # the wheels at rest: nothing the lines above do not say
        what = (f"settled in {ph.settle_time:.2f} s" if ph.settle_time is not None
                else f"attitude {ph.attitude}")
        lines.append(f"{ph.label} {ph.t_start:.1f}-{ph.t_end:.1f} s ({what}): carrier "
                     f"{ph.attitude_error_deg:.4g} deg off at the end, moved "
                     f"{ph.base_translation * 1e3:.2f} mm; wheels peak {ph.peak_wheel_speed:.3g} "
                     f"rad/s, {ph.peak_wheel_torque:.3g} N m, {ph.peak_wheel_momentum:.3g} N m s, "
                     f"{ph.wheel_energy:.3g} J")
    if summary.wheel_peaks:
        top = max(summary.wheel_peaks, key=lambda w: w.peak_speed / w.speed_limit)
        strong = max(summary.wheel_peaks, key=lambda w: w.peak_torque / w.torque_limit)
        lines.append(f"reaction wheels: fastest {top.name} {top.peak_speed:.3g} rad/s "
                     f"({100 * top.peak_speed / top.speed_limit:.1f} % of its top speed), "
                     f"hardest {strong.name} {strong.peak_torque:.3g} N m "
                     f"({100 * strong.peak_torque / strong.torque_limit:.1f} % of its torque)")
    if summary.torque_peaks:
        top = max(summary.torque_peaks, key=lambda p: p.peak / p.limit if p.limit else p.peak)
        lines.append(f"peak joint torque {top.peak:.3g} N m ({top.name} at t={top.time:.2f} s, "
                     f"{100 * top.peak / top.limit:.1f} % of its limit); all joints: "
                     + ", ".join(f"{p.peak:.2g}" for p in summary.torque_peaks) + " N m")
    if summary.steps:
        lines.append(f"base over the mission: {summary.base_rotation_deg:.3f} deg, "
                     f"{summary.base_translation * 1e3:.2f} mm; CoM drift {summary.max_com_drift:.2g} m, "
                     f"|momentum| <= {summary.max_momentum:.2g}")
        if summary.phases and summary.phases[-1].kind == "restabilize":
            lines.append("the carrier's position offset stays: reaction wheels turn it, only a "
                         "thruster could move it back")
    lines.append(describe_verdict(summary.collision))
    if (cov := summary.coverage) is not None:
        lines.append(describe_coverage(cov))
    if summary.steps and summary.wall_time > 0:
        lines.append(f"{summary.steps_per_second:,.0f} control steps/s ({summary.wall_time:.2f} s)")
    return lines


def describe_coverage(c: CoverageSummary) -> str:
    line = f"coverage: {c.verdict.upper()}"
    if c.verdict != "unchecked" or c.sensor_samples:
        line += (f", {c.within_spec_percent:.1f} % of {c.samples} samples looked at within spec "
                 f"(required {c.required:g} %), {c.any_look_percent:.1f} % sighted at all; looks "
                 f"mean {c.mean_looks:.2f}, least {c.least_looks}; {c.sensor_samples} sensor samples")
    if c.detail:
        line += f" ({c.detail})"
    return line


def describe_verdict(c: CollisionSummary) -> str:
    line = f"collision verdict: {c.verdict.upper()}"
    if c.min_distance is not None and c.min_pair is not None and c.min_time is not None:
        line += (f", closest {c.min_distance * 1e3:.1f} mm ({c.min_pair[0]} / {c.min_pair[1]} at "
                 f"t={c.min_time:.2f} s), margin {c.safety_clearance * 1e3:.0f} mm")
    if c.first_time is not None and c.first_pair is not None:
        line += f"; first {c.verdict} at t={c.first_time:.3f} s ({c.first_pair[0]} / {c.first_pair[1]})"
    if c.detail:
        line += f" ({c.detail})"
    return line
