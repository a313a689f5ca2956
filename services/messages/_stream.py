"""Messages the services produce: Plan, RobotState, MissionEvent, MissionSummary."""

from __future__ import annotations

import time
from typing import Annotated, Literal

from pydantic import Field

from ._coverage import CoverageSummary, PlannedCoverage
from ._geometry import FiniteFloat, Frozen, Pose, Vec3
from ._mission import ControlSpec, MissionId, TargetSpec, WheelLimits
from .segments import (  # noqa: F401 - the kinds' planned models are messages too
    Burn,
    PlannedCircle,
    PlannedFlyIn,
    PlannedHold,
    PlannedJoints,
    PlannedLine,
    PlannedSegment,
    PlannedStow,
)

Vec6 = Annotated[list[float], Field(min_length=6, max_length=6)]


class PlannedTargetMotion(Frozen):
    """A target that moves in the mission's frame (services.orbit.target): how, and what its
    motion needs of its model (its centre of mass and inertia in its own frame)."""

    mode: Literal["inertial", "tumbling"]
    rate: Vec3 = [0.0, 0.0, 0.0]  # rad/s, a tumble's body rate at the start
    com: Vec3  # m, in the target's frame
    inertia: Annotated[list[Vec3], Field(min_length=3, max_length=3)]  # kg m², about the CoM


class PlannedOrbit(Frozen):
    """The frame the mission is flown against (services.orbit.OrbitFrame): the orbital rate
    (0: a still world), where the target's centre of mass is in the mission frame (the LVLH
    origin), and the chaser's centre-of-mass velocity relative to it at the start."""

    altitude_km: float | None = None  # None: no orbit (a drift in a still world)
    mean_motion: float  # rad/s
    origin: Vec3  # m, mission frame
    relative_velocity: Vec3  # m/s, LVLH (mission frame axes)
    # A fly-in: the hold point relative to where the mission places the chaser, and its burns.
    start: Vec3 = [0.0, 0.0, 0.0]
    burns: list[Burn] = []


class StartState(Frozen):
    """Where the robot is at t = 0: the base pose and the joint angles (rad), the arm at rest;
    `base_twist` (body frame: linear, angular) non-zero for a carrier that starts turning (its
    centre of mass still: the system's momentum is then that turn's; left out of the JSON when
    zero)."""

    base: Pose
    joints: list[FiniteFloat]
    base_twist: Annotated[list[FiniteFloat], Field(min_length=6, max_length=6)] = Field(
        [0.0] * 6, exclude_if=lambda v: not any(v))


# A model's content digest (services.robot.Catalog): sha256 of its URDF, SRDF and meshes.
Digest = Annotated[str, Field(pattern=r"^([0-9a-f]{64})?$")]


class PlannedTarget(TargetSpec):
    """The mission's target as the planner resolved it: the model's name, its digest and pose."""

    digest: Digest = ""


class Plan(Frozen):
    """Everything the services need to fly and check a mission, resolved: the robot (its
    catalogue name and content digest), the target, its start state, the control settings and
    rates, and the time-parameterised reference (evaluating it needs nothing else:
    services.planner.reference). `path` is a display sampling of the probe. Every consumer
    takes its models by (name, digest): a host that lacks them fetches them over the bus."""

    mission_id: MissionId
    robot: str
    ee_frame: str
    robot_digest: Digest = ""  # "": not resolved through the catalogue (an old plan)
    target: PlannedTarget | None = None
    start: StartState
    control: ControlSpec
    state_rate_hz: float
    realtime_factor: float  # inf: as fast as possible
    safety_clearance: float  # m, what the collision verdict is about
    duration: float
    segments: list[PlannedSegment]
    start_pose: Pose
    path_times: list[float]
    path: list[Vec3]
    retries: int = 0  # the spec's: runs again from the start if its kinematics instance dies
    # The spec's overrides of the reaction wheels' limits (left out of the JSON without).
    wheels: WheelLimits | None = Field(None, exclude_if=lambda v: v is None)
    # In orbit, or drifting: the frame the states are given in (left out of the JSON without).
    orbit: PlannedOrbit | None = Field(None, exclude_if=lambda v: v is None)
    target_motion: PlannedTargetMotion | None = Field(None, exclude_if=lambda v: v is None)
    # The region to cover and the detector, resolved (left out of the JSON without).
    coverage: PlannedCoverage | None = Field(None, exclude_if=lambda v: v is None)


def _empty(v: list) -> bool:
    return not v


def _none(v: object) -> bool:
    return v is None


# What a RobotState of a robot without reaction wheels holds of theirs (trusted() builders).
NO_EXTRAS: dict = {"wheels": [], "wheel_rates": [], "wheel_torques": [], "attitude_error": None,
                   "target_pose": None}


class RobotState(Frozen):
    """One instant of the free-floating robot, all in the inertial frame unless named."""

    mission_id: MissionId
    seq: int
    t: float
    base: Pose
    base_twist: Vec6  # body frame: linear (m/s), angular (rad/s)
    q: list[float]
    dq: list[float]
    ee: Pose
    ee_ref: Pose
    err_pos: float  # m
    err_rot: float  # rad
    momentum: Vec6  # about the system CoM: linear (kg m/s), angular (kg m²/s)
    com: Vec3
    sigma_min: float  # smallest singular value of the generalized Jacobian J*
    rate_limited: bool = False  # the command was over a joint's velocity limit (ends the mission)
    segment: str = ""
    tau: list[float] = []  # N m, the joint torques it takes (no base wrench, no gravity)
    # The reaction wheels (none on a robot without): angle (rad), speed relative to the
    # carrier (rad/s), the torque it takes (N m); and the carrier's attitude error to the
    # attitude control's reference (rad; None while the control is off). Left out of the JSON
    # while empty: a robot without wheels writes the states it always has.
    wheels: list[float] = Field([], exclude_if=_empty)
    wheel_rates: list[float] = Field([], exclude_if=_empty)
    wheel_torques: list[float] = Field([], exclude_if=_empty)
    attitude_error: float | None = Field(None, exclude_if=_none)
    # The target's pose (mission frame) where it moves: inertial in orbit, or tumbling.
    target_pose: Pose | None = Field(None, exclude_if=_none)


# `warning`: something went wrong beside the flight; the mission goes on and its outcome is
# not changed by it (a recorder's `warning` with reason `io`: the mission is not recorded from
# then on, no other recorder took it over). `claimed`: an instance of a service takes the
# mission (one of several instances: services.bus.assign); it changes no status. `released`:
# the instance that claimed it gives it up (a recorder that cannot write, reason `io`); the
# next instance in the mission's ranking takes it over; it changes no status either.
# `artifacts-ready`: the recorder has closed the mission's recording and text log (after its
# end): from then on they are served whole (`detail`: the file). A `queued` or `running` event
# with an `activity` says what the mission is doing now (below); the kinematics publishes one
# when that changes (at most one every 2 s a mission, and a wait only once it has lasted 1 s).
EventKind = Literal["accepted", "claimed", "queued", "planned", "running", "warning", "released",
                    "completed", "failed", "cancelled", "artifacts-ready"]
Status = Literal["completed", "failed", "cancelled"]
TERMINAL: tuple[str, ...] = ("completed", "failed", "cancelled")
# The collision check's verdict: `unchecked` whenever the check did not see the whole mission.
Verdict = Literal["safe", "clearance-violated", "collision", "unchecked"]
# What a mission that has not ended is doing now, as the kinematics flying it says:
# `queued`: waiting for a flight slot on the kinematics; `waiting-for-checker`: for a collision
# service to be alive before it flies (it flies checked, not unchecked); `flying`;
# `waiting-for-check`: the gate holds the flight for the collision check of the states computed
# (the check is behind, or stalled); `waiting-for-verdict`: flown, asking for the verdict.
Activity = Literal["queued", "waiting-for-checker", "flying", "waiting-for-check",
                   "waiting-for-verdict"]
FailureReason = Literal[
    "invalid", "unreachable", "singular", "joint-limit", "rate-limit", "torque-limit", "tracking",
    "collision", "internal", "service-lost", "io", "cancelled", "busy", "wheel-saturated",
    "wheel-torque-limit", "not-settled",
]


class MissionEvent(Frozen):
    """Something that happened to a mission. A terminal event (completed, failed, cancelled)
    is the mission's outcome and carries its collision verdict."""

    mission_id: MissionId
    kind: EventKind
    service: str  # "<service>/<instance>"
    wall_time: float  # unix seconds
    sim_time: float | None = None
    reason: FailureReason | None = None
    detail: str = ""
    verdict: Verdict | None = None  # set on terminal events
    # On `claimed` (and the kinematics' `running`): which run of the mission this is, of how
    # many at most (1 + the spec's retries); a retry starts the mission again from its start.
    attempt: int | None = None
    attempts: int | None = None
    # On `queued` and `running`: what the mission does now (left out of the JSON when none).
    activity: Activity | None = Field(None, exclude_if=_none)

    @property
    def terminal(self) -> bool:
        return self.kind in TERMINAL


def acknowledges(e: MissionEvent) -> bool:
    """Whether the event says the planner has the mission's spec (its submitter stops sending
    it): any event but the claim (or release) of a service other than the planner (collision
    and recorder claim a mission at its first message, which may come before the planner has
    it; a recorder that cannot write releases it as early)."""
    return e.kind not in ("claimed", "released") or e.service.startswith("planner/")


def mission_event(mission_id: str, kind: str, service: str, *, reason: str | None = None,
                  detail: str = "", sim_time: float | None = None, verdict: str | None = None,
                  wall_time: float | None = None, attempt: int | None = None,
                  attempts: int | None = None, activity: str | None = None) -> MissionEvent:
    """The one way a MissionEvent is made (wall time now unless given)."""
    return MissionEvent(mission_id=mission_id, kind=kind, service=service,  # type: ignore[arg-type]
                        wall_time=time.time() if wall_time is None else wall_time,
                        sim_time=sim_time, reason=reason, detail=detail,  # type: ignore[arg-type]
                        verdict=verdict, attempt=attempt, attempts=attempts,  # type: ignore[arg-type]
                        activity=activity)  # type: ignore[arg-type]


class VerdictQuery(Frozen):
    """What the kinematics asks the collision check when a mission's flight has ended (a query
    on the mission's `verdict` key): its verdict over the `states` states flown."""

    mission_id: MissionId
    states: int
    last_seq: int


class CheckProgress(Frozen):
    """The collision service's word, on `gate/<id>/progress`, that it is alive and working
    through a backlog that holds (or will reach) this mission's states: sent about once a
    second a mission it holds, only while messages wait in its inbox and none of this
    mission's Clearances went out in that second. The kinematics' gate waits as long as these
    (or Clearances) come; a checker stalled or stuck sends none."""

    mission_id: MissionId
    service: str  # "collision/<instance>"
    checked: int  # states of this mission checked so far
    backlog: int  # messages waiting in the collision service's inbox


class CancelRequest(Frozen):
    """Stop a mission: the kinematics ends it `cancelled` within 0.5 s (before it flies: at once)."""

    mission_id: MissionId
    requested_by: str = ""
    wall_time: float
    detail: str = ""


class JointRange(Frozen):
    name: str
    min_deg: float
    max_deg: float


class TorquePeak(Frozen):
    """The largest |τ| a joint needed over the mission, when, and its effort limit."""

    name: str
    peak: float  # N m
    time: float  # s
    limit: float  # N m


class Failure(Frozen):
    reason: FailureReason
    time: float
    detail: str


class CircleClosure(Frozen):
    """What the paper's Fig. 8 shows: after a closed circle the probe is back, the base not."""

    t_start: float
    t_end: float
    ee_return_error: float  # m, probe position at end vs start
    base_translation: float  # m
    base_rotation_deg: float  # angle of R_start⁻¹ R_end
    base_rpy_change_deg: Vec3


class StowMotion(Frozen):
    """A stow (the paper's phase 3): where it left the arm, and how the carrier moved meanwhile
    (its attitude control off: the arm's motion turns it)."""

    t_start: float
    t_end: float
    joint_error: float  # rad, max over the joints of |θ(t_end) − θ_stowed|
    base_translation: float  # m
    base_rotation_deg: float  # angle of R_start⁻¹ R_end
    base_rpy_change_deg: Vec3


class WheelPeak(Frozen):
    """A reaction wheel over the mission: its largest speed (relative to the carrier) and
    torque, when, and its limits."""

    name: str
    peak_speed: float  # rad/s
    speed_time: float  # s
    speed_limit: float  # rad/s
    peak_torque: float  # N m
    torque_time: float  # s
    torque_limit: float  # N m


class Phase(Frozen):
    """One segment as flown: the paper's phases (approach, measurement, stow, re-stabilisation)
    are its segments. With reaction wheels: their peaks and energy over it (at the state rate),
    the carrier's attitude error to where its control takes it at the end, and its settling."""

    label: str
    kind: str  # the segment's type
    attitude: str  # off, hold, slew
    t_start: float
    t_end: float  # where it ended (a restabilize: when it settled; a failure: there)
    base_rotation_deg: float  # the carrier's turn over the phase
    base_translation: float  # m, the carrier's move over the phase
    attitude_error_deg: float  # at the end: to its start attitude (off), or to the control's goal
    settle_time: float | None = None  # s from the phase's start (a restabilize that settled)
    peak_wheel_speed: float = 0.0  # rad/s, the largest of any wheel
    peak_wheel_torque: float = 0.0  # N m
    peak_wheel_momentum: float = 0.0  # N m s, a wheel's axial inertia times its speed
    wheel_energy: float = 0.0  # J, ∫ Σ|τ_k θ̇_k| dt


class CatchUpFlown(Frozen):
    """A Cartesian run begun on a moving target (services.kinematics.catch_up): the probe
    moved relative to the reference at `speed` and `rate_deg_s` there, and the flight tracked
    the plan plus an offset that started as the probe did and was gone after `duration`; it
    left the plan by at most `departure`."""

    t: float  # s, the run's first control step
    segment: int  # the plan's segment it starts
    duration: float  # s
    speed: float  # m/s, the probe's speed relative to the reference then
    rate_deg_s: float  # the probe's angular rate relative to the reference then
    departure: float  # m, the bound |Δp| + (16/81) |Δv| duration


class PairDistance(Frozen):
    """Signed distance between two collision bodies (negative: penetration depth), with the
    witness points on each (world frame)."""

    a: str
    b: str
    distance: float
    point_a: Vec3
    point_b: Vec3


class Clearance(Frozen):
    """How far the robot is from touching anything, at one RobotState's time."""

    mission_id: MissionId
    seq: int  # the RobotState's seq
    t: float
    min_distance: float
    closest: PairDistance
    in_collision: bool
    below_margin: bool
    closest_pairs: list[PairDistance]  # the few closest, nearest first


class CollisionSummary(Frozen):
    """The collision verdict of a mission. `unchecked` when the check could not see the whole
    mission (no collision shapes, no collision service, states missed): `detail` says why, and
    the minimum is over the states that were checked (None if none were)."""

    verdict: Verdict
    safety_clearance: float
    min_distance: float | None = None
    min_time: float | None = None
    min_pair: tuple[str, str] | None = None
    first_time: float | None = None  # of the verdict's event (margin violated / contact)
    first_pair: tuple[str, str] | None = None
    pairs_checked: int = 0
    states_checked: int = 0
    checked_from: float | None = None  # t of the first state checked (> 0: the start was missed)
    detail: str = ""
    # The coverage found by the check's pass over the states (services.coverage), carried to
    # the summary with the verdict (MissionSummary.coverage holds it; None here there).
    coverage: CoverageSummary | None = Field(None, exclude_if=lambda v: v is None)


class MissionSummary(Frozen):
    """How a mission ended (decided once: services.kinematics.outcome) and what it measured."""

    mission_id: MissionId
    status: Status
    verdict: Verdict
    failure: Failure | None = None  # why it ended early (failed or cancelled)
    duration: float  # simulated seconds reached
    steps: int
    states: int
    max_err_pos: float
    max_err_rot_deg: float
    base_translation: float  # m, start to end
    base_rotation_deg: float
    base_rpy_change_deg: Vec3
    circles: list[CircleClosure]
    stows: list[StowMotion] = []
    joint_ranges: list[JointRange]
    torque_peaks: list[TorquePeak] = []
    wheel_peaks: list[WheelPeak] = []
    phases: list[Phase] = []
    fly_in: PlannedFlyIn | None = None  # the fly-in flown: its burns, Δv, propellant, arrival
    catch_ups: list[CatchUpFlown] = []  # on a moving target: each Cartesian run's start
    max_momentum: FiniteFloat  # max |h| over the mission
    max_com_drift: FiniteFloat  # m
    min_sigma: float
    rate_limited_steps: int
    wall_time: float  # s
    steps_per_second: float
    collision: CollisionSummary  # the collision check's finding (verdict above)
    # What the probe measured of the mission's coverage region (None: it asked for none).
    coverage: CoverageSummary | None = Field(None, exclude_if=lambda v: v is None)
