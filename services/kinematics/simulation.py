"""The free-floating simulation of one mission: plan in, RobotStates out.

Each control step of length dt (sample-and-hold, as a joint-rate-commanded arm runs):
1. the command θ̇ = J*⁺(ẋ_ff + K e) from the measured pose, where ẋ_ff is the secant twist
   of the plan over the step (exact for the plan), e the pose error now;
2. joints move linearly, θ(t) = θ_k + (t − t_k) θ̇ (exact under the hold);
3. the base follows v_b = G(θ(t)) θ̇, integrated on SE(3) with a 4th-order Magnus step
   (floating.magnus4) from G at the start, middle and end of the step.
The momentum is zero at every instant by construction; the centre of mass stays put up to
the integration error, and both are reported in every state so that tests can check them.
"""

from __future__ import annotations

import copy
import math
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
import pinocchio as pin
import pydantic_core

from services import native
from services.floating import (
    FreeFloating,
    magnus4,
    momentum_twist,
    start_configuration,
    turning_step,
)
from services.floating.dynamics import FreeFloatingDynamics
from services.geometry import matrix_to_quaternion, matrix_to_rpy, rotation_angle
from services.messages import (
    NO_EXTRAS,
    CatchUpFlown,
    CircleClosure,
    Clearance,
    CollisionSummary,
    Failure,
    JointRange,
    MissionSummary,
    Plan,
    PlannedCircle,
    PlannedFlyIn,
    PlannedStow,
    Pose,
    RobotState,
    StowMotion,
    TorquePeak,
    encode,
    trusted,
)
from services.messages.segments import KINDS
from services.orbit import OrbitFrame
from services.orbit.target import TargetMotion
from services.planner.reference import CompiledPlan
from services.robot import Robot, load_robot

from .attitude import AttitudeControl, not_settled_detail, saturated_detail
from .catch_up import CatchUp
from .control import SquareSolver, sigma_min
from .outcome import coverage_outcome, decide
from .phases import PhaseLog


class StateLine(NamedTuple):
    """A RobotState as the bus carries it: its seq and time (what a flight reads of it) and its
    JSON bytes (encode(state)); from `Simulation.lines(numbers=True)` on the compiled loop, the
    state's numbers too (the loop's state array, sliced by `Simulation.layout`)."""

    seq: int
    t: float
    line: bytes
    numbers: np.ndarray | None = None

    @classmethod
    def of(cls, state: RobotState) -> StateLine:
        return cls(state.seq, state.t, encode(state))


# States are built by this module from checked numbers, hundreds of times a second: they skip
# pydantic's validation. Tests validate them against the schema.
def se3_pose(x: pin.SE3) -> Pose:
    return rp_pose(x.translation, x.rotation)


def rp_pose(p: np.ndarray, r: np.ndarray) -> Pose:
    return trusted(Pose, {"position": p.tolist(), "quaternion": matrix_to_quaternion(r)})


@dataclass
class _Stats:
    max_err_pos: float = 0.0
    max_err_rot: float = 0.0
    min_sigma: float = math.inf
    rate_limited_steps: int = 0
    max_momentum: float = 0.0
    max_com_drift: float = 0.0
    tau_peak: np.ndarray | float = 0.0  # |τ| per joint, and when
    tau_peak_t: np.ndarray | float = 0.0
    q_min: np.ndarray | None = None
    q_max: np.ndarray | None = None
    # step -> (base, probe position, joints) at the circles' and stows' ends
    snapshots: dict[int, tuple[pin.SE3, np.ndarray, np.ndarray]] = field(default_factory=dict)


class Simulation:
    """Run with `for state in sim.states(): ...` (a consumer that stops early says why with
    `stop`); then `sim.summary(collision)`. Everything comes from the plan.

    The loop runs compiled (services.native.MissionLoop, the same steps in C++, robots with
    reaction wheels too) unless `core` is "python", FLYALONG_CORE=python is set, the extension
    is not built, or another kinematics is given; the Python loop (`_run`) is the compiled
    one's oracle. `self.core` says which runs."""

    def __init__(self, plan: Plan, robot: Robot | None = None,
                 kinematics: FreeFloating | None = None, core: str = "auto") -> None:
        robot = robot if robot is not None else load_robot(plan.robot, plan.ee_frame,
                                                           plan.robot_digest)
        if plan.wheels is not None:  # the mission's own wheel limits
            robot = robot.with_wheel_limits(plan.wheels.torque_limit, plan.wheels.speed_limit)
        self.robot = robot
        self.plan = plan
        # In orbit (or drifting), the flight runs in a frame that falls with the chaser and
        # does not turn; the plan and the states are in the mission's (services.orbit.frame).
        self.frame = None if plan.orbit is None else _orbit_frame(plan, self.robot)
        self.target_motion = None if plan.target_motion is None else _target_motion(plan)
        # (The reference asks for the target's pose a step ahead of the states: its own copy.)
        self.reference = CompiledPlan(plan) if self.frame is None else FrameReference(
            plan, self.frame, None if self.target_motion is None else _target_motion(plan))
        self.control = plan.control
        # Anything with FreeFloating's methods will do (bench/ runs the numpy SpaceDyn here).
        self.ff = kinematics if kinematics is not None else FreeFloating(self.robot, wheels=True)
        self.dynamics = FreeFloatingDynamics(self.robot)
        self.base0, self.joints0 = start_configuration(plan.start)
        self.rate = self.control.rate_hz
        self.dt = 1.0 / self.rate
        self.steps_total = int(round(plan.duration * self.rate))
        self.decimation = max(1, int(round(self.rate / plan.state_rate_hz)))
        self.failure: Failure | None = None
        self.steps = 0
        self.states_out = 0
        self.t_reached = 0.0
        self.wall_time = 0.0
        # The compiled loop's state array, field by field (name -> slice), once it flies.
        self.layout: dict[str, slice] = {}
        self._stats = _Stats()
        self._last_base = self.base0
        # The steps whose base, probe and joints the summary compares: each circle's and
        # stow's first and last.
        self._snapshot_steps = {
            k for s in plan.segments if isinstance(s, PlannedCircle | PlannedStow)
            for k in _ends(s, self.rate)
        }
        # A part that takes the joints at its start (a stow after a Cartesian segment) is
        # given them at its first control step, by either loop: {step: segment}.
        self._start_steps = dict(self.reference.start_steps(self.rate, self.steps_total))
        if core not in ("auto", "native", "python"):
            raise ValueError(f"core: 'auto', 'native' or 'python', not {core!r}")
        if core == "native" and native.MissionLoop is None:
            raise RuntimeError(native.missing())
        # A carrier that starts turning: the system's momentum (world axes, about its CoM).
        self._h0 = None if not any(plan.start.base_twist) else _start_momentum(
            self.robot, self.base0, self.joints0, np.array(plan.start.base_twist))
        if core == "native" and (self.frame is not None or self._h0 is not None):
            raise RuntimeError("the compiled loop flies a still world from rest only: a mission "
                               "in orbit, drifting or turning flies core 'python'")
        compiled = core == "native" or (core == "auto" and kinematics is None and native.available()
                                        and self.frame is None and self._h0 is None)
        self.core = "native" if compiled else "python"
        self._attitude = None if self.robot.nw == 0 else AttitudeControl(
            plan, self.robot, self.reference.segment_index, self.control.gain_attitude,
            self.control.wheel_margin, self.dt, self._fail)
        self._phases = PhaseLog(plan, self.robot, self.base0)

    def _fail(self, reason: str, t: float, detail: str) -> None:
        self.failure = Failure(reason=reason, time=t, detail=detail)  # type: ignore[arg-type]

    def stop(self, reason: str | None = None, detail: str = "") -> None:
        """The consumer stops the mission at the state it last took (a cancel, a contact):
        call it, then stop iterating. The mission ends at that state's time, failing with
        `reason` if one is given (a contact is the collision check's finding: none)."""
        if reason is not None and self.failure is None:
            self._fail(reason, self.t_reached, detail)

    def states(self) -> Iterator[RobotState]:
        started = time.perf_counter()
        try:
            yield from (self._run_native() if self.core == "native" else self._run())
        finally:
            self.wall_time = time.perf_counter() - started

    def lines(self, numbers: bool = False) -> Iterator[StateLine]:
        """`states()` as the bus carries them: each state's seq, time and JSON bytes, written
        by the compiled loop straight from its numbers (no RobotState built; the Python loop's
        states encoded are its oracle: the same bytes). The same flight, summary and all.
        `numbers`: each line with its state's numbers as well (`StateLine.numbers`, laid out
        as `self.layout`; None from the Python loop)."""
        started = time.perf_counter()
        try:
            yield from (self._run_native(lines=True, numbers=numbers) if self.core == "native"
                        else (StateLine.of(s) for s in self._run()))
        finally:
            self.wall_time = time.perf_counter() - started

    def configurations(self) -> Iterator[tuple[int, float, list[float]]]:
        """`states()` as the collision check reads them: each state's seq, time and Pinocchio q
        (base position, base quaternion x, y, z, w, joints), read from the compiled loop's
        state array with no RobotState built (the Python loop's states give the same numbers).
        The same flight, summary and all: for a flight nobody watches (a sweep's run)."""
        started = time.perf_counter()
        try:
            if self.core == "native":
                yield from self._run_native(configurations=True)
            else:
                yield from ((s.seq, s.t, [*s.base.position, *s.base.quaternion, *s.q])
                            for s in self._run())
        finally:
            self.wall_time = time.perf_counter() - started

    def _native_config(self) -> dict:
        c, r = self.control, self.robot
        return {
            "wheels": r.nw, "wheel_rate_limit": r.wheel_rate_limit,
            "wheel_effort_limit": r.wheel_effort_limit, "gain_attitude": c.gain_attitude,
            "wheel_margin": c.wheel_margin,
            "ee_frame_id": r.ee_frame_id, "rate": self.rate,
            "kp": c.gain_position, "ko": c.gain_orientation, "damping": c.damping,
            "threshold": c.singular_threshold, "bound_pos": c.max_error_position,
            "bound_rot": math.radians(c.max_error_rotation_deg),
            "steps_total": self.steps_total, "decimation": self.decimation,
            "lower": r.lower, "upper": r.upper, "rate_limit": r.rate_limit,
            "effort_limit": r.effort_limit, "joints0": self.joints0,
            "base0_rotation": self.base0.rotation, "base0_translation": self.base0.translation,
            "snapshot_steps": sorted(self._snapshot_steps), "parts": self.reference.arrays(),
            "start_steps": sorted(self._start_steps.items()),
        }

    def _run_native(self, lines: bool = False, numbers: bool = False,
                    configurations: bool = False) -> Iterator:
        """_run's loop compiled: C++ runs the control steps up to each state; the states (or,
        with `lines`, their bytes, written by the C++), the failures' wording and the summary
        are built here, as _run builds them. With wheels the summary's phases are fed here
        from each state, as _run feeds them: the segments whose attitude control began since
        the last state (the loop's `segment_starts`: each one's first step and the base there),
        then the state's wheel rates and torques, and the base (`base()`, the matrix itself)."""
        try:
            loop = native.MissionLoop(self.robot.model, self._native_config())
        except RuntimeError as exc:  # the base block singular: a massless robot
            raise np.linalg.LinAlgError(str(exc)) from exc
        at, field = 0, {}
        for name, size in loop.state_layout():  # the loop's own account of its state array
            field[name], at = slice(at, at + size), at + size
        self.layout = field
        bx, bq, tw, qq, dq = (field[f] for f in ("base_position", "base_quaternion",
                                                 "base_twist", "q", "dq"))
        ex, eq, rx, rq = (field[f] for f in ("ee_position", "ee_quaternion", "ref_position",
                                             "ref_quaternion"))
        ep, er, mom, cm, sg, lim, tq = (field[f] for f in ("err_pos", "err_rot", "momentum",
                                                           "com", "sigma_min", "rate_limited",
                                                           "tau"))
        segment_index, segments, mission_id = self.reference.segment_index, self.plan.segments, \
            self.plan.mission_id
        head = b'{"mission_id":' + pydantic_core.to_json(mission_id) + b',"seq":'
        labels = [pydantic_core.to_json(s.label) for s in segments]
        wheeled, phases = self.robot.nw > 0, self._phases
        pinocchio_q = np.r_[bx, bq, qq]  # of the state array: Pinocchio's q (configurations)
        if wheeled:
            wh, wr, wt, ac, ae = (field[f] for f in ("wheels", "wheel_rates", "wheel_torques",
                                                     "attitude_control", "attitude_error"))
        try:
            while True:
                try:
                    code = loop.advance()
                except RuntimeError as exc:
                    raise np.linalg.LinAlgError(str(exc)) from exc
                if code < 0:
                    return
                self.steps, self.t_reached = loop.steps, loop.t_reached
                self.states_out += 1
                if self.failure is None and (f := loop.failure())["code"]:
                    self._native_failure(f, loop.state()[dq].tolist())
                if wheeled:  # the summary's phases, fed as _run feeds them (_torques, _state)
                    for i, t_start, base in loop.segment_starts():
                        phases.begin(i, t_start, pin.SE3(base))
                    a = loop.state()
                    t, rates, taus = float(a[field["t"]][0]), a[wr], a[wt]
                    phases.wheels(t, rates, taus)
                    phases.state(t, pin.SE3(loop.base()), rates, taus)
                if configurations:
                    k, t = loop.seq_t()
                    yield int(k), t, loop.state()[pinocchio_q].tolist()
                    if code == 1:
                        return
                    continue
                if lines:
                    k, t = loop.seq_t()
                    yield StateLine(int(k), t, loop.state_line(head, labels[segment_index(t)]),
                                    loop.state() if numbers else None)
                    if code == 1:
                        return
                    continue
                v = loop.state().tolist()
                k, t = int(v[field["seq"]][0]), v[field["t"]][0]
                wheels = NO_EXTRAS if not wheeled else {
                    **NO_EXTRAS, "wheels": v[wh], "wheel_rates": v[wr], "wheel_torques": v[wt],
                    "attitude_error": v[ae][0] if v[ac][0] > 0.0 else None}
                yield trusted(RobotState, dict(
                    mission_id=mission_id, seq=k, t=t,
                    base=trusted(Pose, {"position": v[bx], "quaternion": v[bq]}),
                    base_twist=v[tw], q=v[qq], dq=v[dq],
                    ee=trusted(Pose, {"position": v[ex], "quaternion": v[eq]}),
                    ee_ref=trusted(Pose, {"position": v[rx], "quaternion": v[rq]}),
                    err_pos=v[ep][0], err_rot=v[er][0], momentum=v[mom], com=v[cm],
                    sigma_min=v[sg][0], rate_limited=v[lim][0] > 0.0,
                    segment=segments[segment_index(t)].label, tau=v[tq], **wheels,
                ))
                if code == 1:
                    return
        finally:
            self._native_stats(loop)

    def _native_failure(self, f: dict, dq: list[float]) -> None:
        t, j = f["t"], f["joint"]
        match f["code"]:
            case 1:
                self._fail("internal", t, "the state is no longer finite")
            case 2 | 3:
                sigma = None if math.isnan(f["sigma"]) else f["sigma"]
                self._fail_tracking(t, f["e_pos"], f["e_rot"], sigma)
            case 4:
                self._fail_rate_limit(t, np.array(dq))
            case 5:
                self._fail("joint-limit", t, self._joint_limit_detail(j, f["value"]))
            case 6:
                self._fail_torque_limit(t, j, f["value"])
            case 7:
                self._fail("wheel-saturated", t, saturated_detail(self.robot, j, f["value"]))
            case 8:
                self._fail("wheel-torque-limit", t, self._wheel_torque_detail(j, f["value"]))
            case 9:
                self._fail("not-settled", t, not_settled_detail(
                    self.plan.segments[f["segment"]], t, f["value"], f["spin"]))
            case code:
                raise RuntimeError(f"the compiled loop reported an unknown failure {code}")

    def _native_stats(self, loop: native.MissionLoop) -> None:
        d = loop.stats()
        st = self._stats
        st.max_err_pos, st.max_err_rot = d["max_err_pos"], d["max_err_rot"]
        st.min_sigma, st.rate_limited_steps = d["min_sigma"], d["rate_limited_steps"]
        st.max_momentum, st.max_com_drift = d["max_momentum"], d["max_com_drift"]
        if d["tau_started"]:
            st.tau_peak, st.tau_peak_t = d["tau_peak"].copy(), d["tau_peak_t"].copy()
        st.q_min, st.q_max = d["q_min"].copy(), d["q_max"].copy()
        st.snapshots = {int(k): (pin.SE3(h), p.copy(), q.copy())
                        for k, (h, p, q) in d["snapshots"].items()}
        self._last_base = pin.SE3(d["last_base"])
        self.steps, self.t_reached = loop.steps, loop.t_reached
        if d["settled"] and self._attitude is not None:  # what summary() reads of the control
            att = self._attitude
            att.settled, att.index, att.settle_time = True, d["settle_index"], d["settle_time"]

    def _run(self) -> Iterator[RobotState]:
        # The hot loop: everything per step is a handful of numpy/Pinocchio calls on small
        # arrays, so locals are bound once and the rare branches (a failure, a state to
        # publish, a joint-limit look) are kept out of the common path.
        c, robot, ff, dt, rate = self.control, self.robot, self.ff, self.dt, self.rate
        kp, ko = c.gain_position, c.gain_orientation
        damping, threshold = c.damping, c.singular_threshold
        bound_pos, bound_rot = c.max_error_position, math.radians(c.max_error_rotation_deg)
        inv_limit = 1.0 / robot.rate_limit
        target, terms, base_twist = self.reference.target, ff.terms, ff.base_twist
        log3, exp6, sqrt = pin.log3, pin.exp6, math.sqrt
        umax = np.maximum.reduce  # ndarray.max() goes through a Python wrapper
        snapshot_steps, decimation, steps_total = self._snapshot_steps, self.decimation, self.steps_total
        start_steps, begin = self._start_steps, self.reference.begin
        catch_steps = {} if self.frame is None else self.reference.catch_steps(rate, steps_total)
        solver = SquareSolver()
        cmd, matmul = solver.halves, np.matmul
        n = robot.n
        # θ and θ̇ are every joint's, the arm's then the wheels' (robots without: the arm's).
        x, theta = self.base0, robot.padded(self.joints0).copy()
        g, jstar, ee = terms(theta)  # G, J*, probe placement (base frame) at θ
        com0 = x.act(ff.com())
        st = self._stats
        st.q_min, st.q_max = theta[:n].copy(), theta[:n].copy()
        p_ref, r_ref, q_ref = target(0.0)
        zero3 = np.zeros(3)
        prev_rates = np.zeros(len(theta))  # at rest before the start
        check_in = 0
        self._max_step = dt * robot.rate_limit
        wheeled = robot.nw > 0
        attitude = self._attitude
        wheel_law, e_att = None, None
        h0, drift = self._h0, self._drift
        moving = self.frame is not None
        u0 = None  # the base twist the momentum gives (h₀ ≠ 0 only)
        for k in range(steps_total + 1):
            t = k / rate
            if h0 is not None:
                u0 = drift(theta, x.rotation)
            if k in start_steps:  # the segment starts from the joints the arm has now
                begin(start_steps[k], theta[:n])
                p_ref, r_ref, q_ref = target(t)
            if k in catch_steps:  # a Cartesian run starts from the probe's motion
                self._catch(catch_steps[k], t, x, theta, prev_rates, jstar, ee, u0)
                p_ref, r_ref, q_ref = target(t)
            if wheeled:
                at_segment = attitude.index
                wheel_law = attitude.at(t, x.rotation, theta, g, jstar, prev_rates)
                e_att = attitude.error
                if attitude.index != at_segment:
                    self._phases.begin(attitude.index, t, x if self.frame is None
                                       else self.frame.to_mission(t, x))
            last = k == steps_total
            # (After the plan's end its last pose holds: still in the mission's frame, which may
            # move in the flight's.)
            p_next, r_next, q_next = (p_ref, r_ref, q_ref) if last and not moving else \
                target((k + 1) / rate)
            rb = x.rotation
            xe = x * ee  # kept while p_e and r_e, views into it, are in use
            p_e, r_e = xe.translation, xe.rotation
            if wheeled:
                wb, wc, jarm = wheel_law
            else:
                jarm = jstar
            if q_ref is not None:  # joint-space segment: track the joints directly
                ff_rates = (q_next - q_ref) * rate if q_next is not None else 0.0
                rates = ff_rates + kp * (q_ref - theta[:n])
                if wheeled:
                    rates = np.concatenate([rates, wc + wb @ rates])
                sigma = sigma_min(jarm)
                p_show, r_show = p_e, r_e
                e_pos = e_rot = 0.0
            else:
                e_lin = p_ref - p_e
                e_ang = log3(r_ref @ r_e.T)
                if p_next is None or r_next is None:
                    v_ff, w_ff = zero3, zero3
                else:
                    # Secant twist of the plan over the step: exact for the plan.
                    v_ff = (p_next - p_ref) * rate
                    w_ff = zero3 if r_next is r_ref else log3(r_next @ r_ref.T) * rate
                # Both halves into the base frame at once: the rows of [a; b] R are (Rᵀa)ᵀ, (Rᵀb)ᵀ.
                w_cmd = ko * e_ang if w_ff is zero3 else w_ff + ko * e_ang
                matmul(np.array((v_ff + kp * e_lin, w_cmd)), rb, out=cmd)
                if u0 is not None:  # what the momentum moves the probe by is given too
                    solver.x -= ff.probe_twist_of_base(u0)
                if wheeled:  # the wheels' part of the probe's twist is given: the arm's rest
                    solver.x -= jstar[:, n:] @ wc
                    arm, sigma = solver.solve(jarm, damping, threshold)
                    rates = np.concatenate([arm, wc + wb @ arm])
                else:
                    rates, sigma = solver.solve(jstar, damping, threshold)
                e1, e2, e3 = e_lin.tolist()
                e4, e5, e6 = e_ang.tolist()
                e_pos = sqrt(e1 * e1 + e2 * e2 + e3 * e3)
                e_rot = sqrt(e4 * e4 + e5 * e5 + e6 * e6)
                p_show, r_show = p_ref, r_ref
                if e_pos > st.max_err_pos:
                    st.max_err_pos = e_pos
                if e_rot > st.max_err_rot:
                    st.max_err_rot = e_rot
            limited = float(umax(np.abs(rates[:n]) * inv_limit)) > 1.0
            if sigma is not None and sigma < st.min_sigma:
                st.min_sigma = sigma
            if k in snapshot_steps:
                st.snapshots[k] = (x, p_e.copy(), theta[:n].copy()) if self.frame is None else (
                    self.frame.to_mission(t, x), self.frame.point_to_mission(t, p_e), theta[:n].copy())
            v0 = g @ rates if u0 is None else g @ rates + u0
            # Within the bounds (and not NaN: a NaN fails both comparisons) nothing can fail.
            failing = not (e_pos <= bound_pos and e_rot <= bound_rot) and \
                self._check(t, e_pos, e_rot, sigma)
            if limited:
                st.rate_limited_steps += 1
                if not failing:  # the motors cannot: the mission as planned is not flyable
                    self._fail_rate_limit(t, rates[:n])
                    failing = True
            settled = False
            if wheeled:
                failing = failing or attitude.check(t, rates[n:], v0, x.rotation, last)
                settled = attitude.settled
            if k % decimation == 0 or last or failing or settled:
                if sigma is None:  # known to be above the threshold; now its value
                    sigma = sigma_min(jarm)
                    st.min_sigma = min(st.min_sigma, sigma)
                tau = self._torques(t, theta, g, rates, prev_rates, u0)
                failing = failing or self.failure is not None
                yield self._state(k, t, x, theta, rates, v0, p_e, r_e, p_show, r_show, e_pos,
                                  e_rot, ff.com(), com0, sigma, limited, tau, e_att)
            self.t_reached = t
            if last or failing or settled:
                return
            theta_next = theta + dt * rates
            if check_in > 0:
                check_in -= 1
            elif (margin := self._limit_margin(theta_next[:n])) < 0.0:
                self._fail_joint_limit(t, theta_next[:n])
                sigma = sigma_min(jarm) if sigma is None else sigma
                tau = self._torques(t, theta, g, rates, prev_rates, u0)
                yield self._state(k, t, x, theta, rates, v0, p_e, r_e, p_show, r_show, e_pos,
                                  e_rot, ff.com(), com0, sigma, limited, tau, e_att)
                return
            else:
                # Rates never exceed their limits (that ends the mission), so no joint can reach
                # a limit sooner than `margin` / (its largest step): the check can wait until
                # then, exactly.
                check_in = min(int(margin) - 1, 100)
            vm = base_twist(0.5 * (theta + theta_next), rates)
            g, jstar, ee = terms(theta_next)
            if u0 is None:
                x = x * exp6(magnus4(v0, vm, g @ rates, dt))
            else:
                x = self._turning_step(x, theta, theta_next, v0, vm, g @ rates, u0)
            theta = theta_next
            prev_rates = rates
            p_ref, r_ref, q_ref = p_next, r_next, q_next
            self.steps = k + 1
            self._last_base = x

    def _catch(self, i: int, t: float, x: pin.SE3, theta: np.ndarray, rates: np.ndarray,
               jstar: np.ndarray, ee: pin.SE3, u0: np.ndarray | None) -> None:
        """Segment i's Cartesian run starts: the reference catches up from the probe's pose
        and its twist at the rates of the step before (the momentum's share with h₀ ≠ 0)."""
        twist = jstar @ rates
        if u0 is not None:
            twist = twist + self.ff.probe_twist_of_base(u0)
        xe = x * ee
        rb = x.rotation
        self.reference.catch(i, t, self.dt, (xe.translation.copy(), xe.rotation.copy()),
                             (rb @ twist[:3], rb @ twist[3:]))

    def _limit_margin(self, theta: np.ndarray) -> float:
        """Distance to the nearest joint limit, in steps of that joint at its rate limit."""
        r = self.robot
        return float((np.minimum(theta - r.lower, r.upper - theta) / self._max_step).min())

    def _fail_joint_limit(self, t: float, theta_next: np.ndarray) -> None:
        r = self.robot
        j = int(np.argmax((theta_next < r.lower) | (theta_next > r.upper)))
        self._fail("joint-limit", t, self._joint_limit_detail(j, float(theta_next[j])))

    def _joint_limit_detail(self, j: int, value: float) -> str:
        r = self.robot
        return (f"{r.joint_names[j]} would leave [{math.degrees(r.lower[j]):.1f}, "
                f"{math.degrees(r.upper[j]):.1f}] deg (at {math.degrees(value):.3f} deg)")

    def _check(self, t: float, e_pos: float, e_rot: float, sigma: float | None) -> bool:
        c = self.control
        if math.isnan(e_pos) or math.isnan(e_rot):
            self._fail("internal", t, "the state is no longer finite")
            return True
        if e_pos > c.max_error_position or e_rot > math.radians(c.max_error_rotation_deg):
            self._fail_tracking(t, e_pos, e_rot, sigma)
            return True
        return False

    def _fail_tracking(self, t: float, e_pos: float, e_rot: float, sigma: float | None) -> None:
        c = self.control
        what = (f"tracking error {e_pos * 1000:.2f} mm / {math.degrees(e_rot):.3f} deg over "
                f"the bound {c.max_error_position * 1000:.2f} mm / {c.max_error_rotation_deg} deg")
        if sigma is not None and sigma < c.singular_threshold:
            self._fail("singular", t, f"{what}, near a singularity (sigma_min {sigma:.2e})")
        else:
            self._fail("tracking", t, what)

    def _state(self, k: int, t: float, x: pin.SE3, theta: np.ndarray, rates: np.ndarray,
               v0: np.ndarray, p_e: np.ndarray, r_e: np.ndarray, p_ref: np.ndarray,
               r_ref: np.ndarray, e_pos: float, e_rot: float, com_base: np.ndarray,
               com0: np.ndarray, sigma: float, limited: bool, tau: np.ndarray,
               e_att: float | None = None) -> RobotState:
        h = self.ff.momentum(x, theta, v0, rates)
        n = self.robot.n
        com = x.act(com_base)
        st = self._stats
        kept = h if self._h0 is None else h - self._h0  # the stat: how well it is kept
        st.max_momentum = max(st.max_momentum, float(np.maximum.reduce(np.abs(kept))))
        d = com - com0
        st.max_com_drift = max(st.max_com_drift, math.sqrt(float(d @ d)))
        if self.frame is not None:  # into the mission's frame (the momentum stays inertial)
            f = self.frame
            v0 = f.twist_to_mission(t, x, v0)
            m = f.map(t)
            x, com = m * x, m.act(com)
            p_e, r_e = m.act(p_e), m.rotation @ r_e
            p_ref, r_ref = m.act(p_ref), m.rotation @ r_ref
        np.minimum(st.q_min, theta[:n], out=st.q_min)
        np.maximum(st.q_max, theta[:n], out=st.q_max)
        self.states_out += 1
        self.t_reached = t
        i = self.reference.segment_index(t)
        label = self.plan.segments[i].label
        state = dict(
            mission_id=self.plan.mission_id, seq=k, t=t, base=se3_pose(x), base_twist=v0.tolist(),
            q=theta[:n].tolist(), dq=rates[:n].tolist(), ee=rp_pose(p_e, r_e),
            ee_ref=rp_pose(p_ref, r_ref), err_pos=e_pos, err_rot=e_rot, momentum=h.tolist(),
            com=com.tolist(), sigma_min=sigma, rate_limited=limited, segment=label,
            tau=tau[:n].tolist(),
        )
        state.update(NO_EXTRAS)
        if self.robot.nw:
            state.update(wheels=theta[n:].tolist(), wheel_rates=rates[n:].tolist(),
                         wheel_torques=tau[n:].tolist(), attitude_error=e_att)
            self._phases.state(t, x, rates[n:], tau[n:])
        if self.target_motion is not None:
            state["target_pose"] = se3_pose(self.target_motion.pose(t))
        return trusted(RobotState, state)

    def _drift(self, theta: np.ndarray, rotation: np.ndarray) -> np.ndarray:
        return momentum_twist(self.ff, theta, rotation, self._h0)

    def _turning_step(self, x: pin.SE3, theta: np.ndarray, theta_next: np.ndarray,
                      v0: np.ndarray, vm_joints: np.ndarray, v1_joints: np.ndarray,
                      u0: np.ndarray) -> pin.SE3:
        return turning_step(self.ff, x, theta, theta_next, v0, vm_joints, v1_joints, u0,
                            self._h0, self.dt)

    def _torques(self, t: float, theta: np.ndarray, base_map: np.ndarray, rates: np.ndarray,
                 prev_rates: np.ndarray, drift: np.ndarray | None = None) -> np.ndarray:
        """The joint torques the flight needs at this state (services.floating.dynamics); their
        peaks, and the effort limit (the first state over it ends the mission, `torque-limit`).

        A commanded rate θ̇_k is held over [t_k, t_k+dt]: it is the mean joint velocity over that
        step, i.e. the velocity of the smooth motion through the states at the step's middle.
        At the state itself that motion has θ̇ = (θ̇_{k−1} + θ̇_k)/2 and θ̈ = (θ̇_k − θ̇_{k−1})/dt
        (central differences: second order), and the base twist G(θ_k) θ̇ that goes with it."""
        smooth = 0.5 * (rates + prev_rates)
        accel = (rates - prev_rates) * self.rate
        base = base_map @ smooth if drift is None else base_map @ smooth + drift
        tau = self.dynamics.torques(theta, base, smooth, accel)
        st = self._stats
        n = self.robot.n
        mag = np.abs(tau[:n])
        if isinstance(st.tau_peak, float):  # the first state
            st.tau_peak, st.tau_peak_t = np.zeros_like(mag), np.zeros_like(mag)
        np.copyto(st.tau_peak_t, t, where=mag > st.tau_peak)
        np.maximum(st.tau_peak, mag, out=st.tau_peak)
        if (mag > self.robot.effort_limit).any() and self.failure is None:
            j = int(np.argmax(mag / self.robot.effort_limit))
            self._fail_torque_limit(t, j, float(tau[j]))
        if self.robot.nw:
            self._phases.wheels(t, rates[n:], tau[n:])
            over = np.abs(tau[n:]) / self.robot.wheel_effort_limit
            j = int(np.argmax(over))
            if over[j] > 1.0 and self.failure is None:
                self._fail("wheel-torque-limit", t, self._wheel_torque_detail(j, float(tau[n + j])))
        return tau

    def _wheel_torque_detail(self, j: int, tau: float) -> str:
        r = self.robot
        return (f"{r.wheel_names[j]} needs {tau:+.4f} N m, over its torque limit of "
                f"{r.wheel_effort_limit[j]:g} N m")

    def _fail_torque_limit(self, t: float, j: int, tau: float) -> None:
        r = self.robot
        self._fail("torque-limit", t, f"{r.joint_names[j]} needs {tau:+.3f} N m, over its "
                   f"effort limit of {r.effort_limit[j]:g} N m")

    def _fail_rate_limit(self, t: float, rates: np.ndarray) -> None:
        r = self.robot
        j = int(np.argmax(np.abs(rates) / r.rate_limit))
        self._fail("rate-limit", t, f"{r.joint_names[j]} needs {rates[j]:+.4f} rad/s, over its "
                   f"velocity limit of {r.rate_limit[j]:g} rad/s")

    def summary(self, collision: CollisionSummary,
                contact: Clearance | None = None) -> MissionSummary:
        """The mission's summary, its outcome decided (services.kinematics.outcome) from this
        simulation's failure, the collision check's verdict and the contact it saw."""
        collision, coverage = coverage_outcome(self.plan, collision, self.states_out)
        status, verdict, failure, collision = decide(self.failure, collision, self.states_out,
                                                     contact)
        st = self._stats
        closures = []
        for seg in self.plan.segments:
            if not isinstance(seg, PlannedCircle):
                continue
            k0, k1 = _ends(seg, self.rate)
            if k0 in st.snapshots and k1 in st.snapshots:
                (xa, pa, _), (xb, pb, _) = st.snapshots[k0], st.snapshots[k1]
                closures.append(_closure(seg.t0, seg.t0 + seg.duration, xa, pa, xb, pb))
        stows = []
        for seg in self.plan.segments:
            k0, k1 = _ends(seg, self.rate)
            if isinstance(seg, PlannedStow) and k0 in st.snapshots and k1 in st.snapshots:
                (xa, _, _), (xb, _, qb) = st.snapshots[k0], st.snapshots[k1]
                stows.append(_stow_motion(seg, xa, xb, qb))
        x_end = self._last_base
        if self.frame is not None:  # the base where the flight left it, in the mission's frame
            x_end = self.frame.to_mission(self.steps / self.rate, x_end)
        drift = self.base0.inverse() * x_end
        if self._attitude is not None and self._attitude.settled:
            self._phases.settled(self._attitude.index, self._attitude.settle_time)
        qmin = st.q_min if st.q_min is not None else self.joints0
        qmax = st.q_max if st.q_max is not None else self.joints0
        return MissionSummary(
            mission_id=self.plan.mission_id,
            status=status,
            verdict=verdict,
            failure=failure,
            duration=self.t_reached,
            steps=self.steps,
            states=self.states_out,
            max_err_pos=st.max_err_pos,
            max_err_rot_deg=math.degrees(st.max_err_rot),
            base_translation=float(np.linalg.norm(x_end.translation - self.base0.translation)),
            base_rotation_deg=math.degrees(rotation_angle(drift.rotation)),
            base_rpy_change_deg=np.degrees(matrix_to_rpy(drift.rotation)).tolist(),
            circles=closures,
            stows=stows,
            joint_ranges=[JointRange(name=n, min_deg=math.degrees(a), max_deg=math.degrees(b))
                          for n, a, b in zip(self.robot.joint_names, qmin, qmax, strict=True)],
            torque_peaks=[TorquePeak(name=n, peak=float(p), time=float(tp), limit=float(lim))
                          for n, p, tp, lim in zip(self.robot.joint_names,
                                                   np.broadcast_to(st.tau_peak, self.robot.n),
                                                   np.broadcast_to(st.tau_peak_t, self.robot.n),
                                                   self.robot.effort_limit, strict=True)],
            wheel_peaks=self._phases.wheel_peaks(),
            phases=self._phases.phases(),
            fly_in=next((s for s in self.plan.segments if isinstance(s, PlannedFlyIn)
                         and s.t0 + s.duration <= self.t_reached), None),
            catch_ups=[CatchUpFlown(t=c.t0, segment=i, duration=c.tau, speed=c.speed,
                                    rate_deg_s=math.degrees(c.rate), departure=c.departure)
                       for i, c in getattr(self.reference, "caught", [])],
            max_momentum=st.max_momentum,
            max_com_drift=st.max_com_drift,
            min_sigma=st.min_sigma if math.isfinite(st.min_sigma) else 0.0,
            rate_limited_steps=st.rate_limited_steps,
            wall_time=self.wall_time,
            steps_per_second=self.steps / self.wall_time if self.wall_time > 0 else 0.0,
            collision=collision,
            coverage=coverage,
        )


def _closure(t0: float, t1: float, xa: pin.SE3, pa: np.ndarray, xb: pin.SE3,
             pb: np.ndarray) -> CircleClosure:
    rel = xa.rotation.T @ xb.rotation
    return CircleClosure(
        t_start=t0, t_end=t1, ee_return_error=float(np.linalg.norm(pb - pa)),
        base_translation=float(np.linalg.norm(xb.translation - xa.translation)),
        base_rotation_deg=math.degrees(rotation_angle(rel)),
        base_rpy_change_deg=np.degrees(matrix_to_rpy(rel)).tolist(),
    )


def _ends(seg: PlannedCircle | PlannedStow, rate: float) -> tuple[int, int]:
    """The control steps at a segment's start and end."""
    return int(round(seg.t0 * rate)), int(round((seg.t0 + seg.duration) * rate))


def _stow_motion(seg: PlannedStow, xa: pin.SE3, xb: pin.SE3, q_end: np.ndarray) -> StowMotion:
    rel = xa.rotation.T @ xb.rotation
    return StowMotion(
        t_start=seg.t0, t_end=seg.t0 + seg.duration,
        joint_error=float(np.max(np.abs(q_end - np.array(seg.goal)))),
        base_translation=float(np.linalg.norm(xb.translation - xa.translation)),
        base_rotation_deg=math.degrees(rotation_angle(rel)),
        base_rpy_change_deg=np.degrees(matrix_to_rpy(rel)).tolist(),
    )


def _orbit_frame(plan: Plan, robot: Robot) -> OrbitFrame:
    """The plan's orbit as the map between the flight's frame and the mission's: the system's
    centre of mass at the start is where the Clohessy–Wiltshire drift starts from."""
    base, joints = start_configuration(plan.start)
    data = robot.model.createData()
    c0 = pin.centerOfMass(robot.model, data, robot.configuration(base, joints)).copy()
    return OrbitFrame.of(plan.orbit, c0)


def _start_momentum(robot: Robot, base: pin.SE3, joints: np.ndarray,
                    twist: np.ndarray) -> np.ndarray:
    """The system's centroidal momentum (world axes, about its CoM) with the carrier's body
    twist `twist` and the arm at rest."""
    q = robot.configuration(base, joints)
    v = np.zeros(robot.model.nv)
    v[:6] = twist
    return pin.computeCentroidalMomentum(robot.model, robot.model.createData(), q, v).vector.copy()


class FrameReference(CompiledPlan):
    """The plan's reference, given in the mission's frame, in the flight's: a Cartesian pose
    moved into it at each time (the feed-forward, the secant over a step, then carries the
    frame's motion too); joints as they are. Each Cartesian run starts with a catch-up from
    the probe's own motion (services.kinematics.catch_up), `catch` at its first step."""

    def __init__(self, plan: Plan, frame: OrbitFrame, target: TargetMotion | None) -> None:
        super().__init__(plan)
        self.frame, self.moving = frame, target
        # On a moving target the plan's poses are its at the start: they move with it.
        self._t0 = None if target is None else target.pose(0.0)
        self.catch_up_s = plan.control.catch_up_s
        self._catch: CatchUp | None = None
        self.caught: list[tuple[int, CatchUp]] = []  # (segment, its catch-up), in time order

    def catch_steps(self, rate: float, steps_total: int) -> dict[int, int]:
        """{control step: segment}: the first step of every Cartesian run (a Cartesian
        segment at the start, or after one that is not), as the loops find a time's segment."""
        out = {}
        for i, seg in enumerate(self.segments):
            cartesian = KINDS[seg.type].needs_pose
            if not cartesian or (i > 0 and KINDS[self.segments[i - 1].type].needs_pose):
                continue
            if (k := self.first_step(i, rate, steps_total)) is not None:
                out[k] = i
        return out

    def catch(self, i: int, t: float, dt: float, probe: tuple[np.ndarray, np.ndarray],
              probe_twist: tuple[np.ndarray, np.ndarray]) -> None:
        """Segment i's run starts at t with the probe at `probe`, moving at `probe_twist`
        (linear, angular; the flight's frame): the reference catches up from there."""
        self._catch = None
        seg = self.segments[i]
        tau = min(self.catch_up_s, seg.t0 + seg.duration - t)
        if tau <= dt:
            return
        p0, r0, _ = self.target(t)
        # A step ahead on a copy: the target's motion is integrated forward only, and the
        # loop asks for t again.
        moving = self.moving
        self.moving = copy.deepcopy(moving)
        p1, r1, _ = self.target(t + dt)
        self.moving = moving
        self._catch = CatchUp.between(t, tau, probe, probe_twist, (p0, r0),
                                      ((p1 - p0) / dt, pin.log3(r1 @ r0.T) / dt))
        self.caught.append((i, self._catch))

    def target(self, t: float):
        p, r, q = super().target(t)
        if p is None:
            return p, r, q
        if self.moving is not None:
            carry = self.moving.pose(t) * self._t0.inverse()
            p, r = carry.act(p), carry.rotation @ r
        p, r = self.frame.to_flight(t, p, r)
        if self._catch is not None and self._catch.active(t):
            p, r = self._catch.apply(t, p, r)
        return p, r, q


def _target_motion(plan: Plan) -> TargetMotion:
    """The plan's moving target in the mission's frame."""
    m, o = plan.target_motion, plan.orbit
    r0 = pin.SE3(plan.target.pose.matrix(), np.array(plan.target.pose.position, float)).rotation
    return TargetMotion(0.0 if o is None else o.mean_motion,
                        np.zeros(3) if o is None else np.array(o.origin, float), r0,
                        np.array(m.com, float), np.array(m.inertia, float), m.mode,
                        np.array(m.rate, float))
