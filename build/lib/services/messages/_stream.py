"""Messages the services produce: Plan, RobotState, MissionEvent, MissionSummary."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field

from ._geometry import FiniteFloat, Frozen, Pose, Quat, Vec3
from ._mission import MissionId, Profile

Vec6 = Annotated[list[float], Field(min_length=6, max_length=6)]


class PlannedLine(Frozen):
    """Pose to pose: p = p0 + s(τ)(p1 − p0), R = R0 Exp(s(τ) log(R0ᵀR1)), quintic s."""

    type: Literal["line"]
    t0: float
    duration: float
    start: Pose
    end: Pose
    label: str = "line"


class PlannedCircle(Frozen):
    """Eq. (12): p = c + R_c [r cos θc, r sin θc, 0]ᵀ with θc(t) of the given profile."""

    type: Literal["circle"]
    t0: float
    duration: float
    frame: Pose
    radius: float
    sign: Literal[1, -1]  # +1 ccw about the frame's z axis
    profile: Profile
    blend: float
    angle: float  # θc(tf) = 2π·turns
    orientation: Quat
    label: str = "circle"


class PlannedJoints(Frozen):
    """Joint-space path, quintic between consecutive waypoints, each `step` seconds."""

    type: Literal["joints"]
    t0: float
    duration: float
    waypoints: list[list[float]]  # the first is the start
    step: float
    label: str = "joints"


class PlannedHold(Frozen):
    type: Literal["hold"]
    t0: float
    duration: float
    pose: Pose
    joints: list[float] | None = None  # a hold after a joint path holds the joints
    label: str = "hold"


PlannedSegment = Annotated[
    PlannedLine | PlannedCircle | PlannedJoints | PlannedHold, Field(discriminator="type")
]


class Plan(Frozen):
    """The time-parameterised reference of a mission, complete: evaluating it needs nothing
    else (services.planner.reference). `path` is a display sampling of the probe positions."""

    mission_id: MissionId
    duration: float
    segments: list[PlannedSegment]
    start_pose: Pose
    path_times: list[float]
    path: list[Vec3]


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
    rate_limited: bool = False
    segment: str = ""


EventKind = Literal["accepted", "planned", "running", "completed", "failed"]
FailureReason = Literal[
    "invalid", "unreachable", "singular", "joint-limit", "tracking", "collision", "internal",
    "service-lost", "io",
]


class MissionEvent(Frozen):
    mission_id: MissionId
    kind: EventKind
    service: str
    wall_time: float  # unix seconds
    sim_time: float | None = None
    reason: FailureReason | None = None
    detail: str = ""


class JointRange(Frozen):
    name: str
    min_deg: float
    max_deg: float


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
    """The collision verdict of a mission."""

    verdict: Literal["safe", "clearance-violated", "collision"]
    safety_clearance: float
    min_distance: float
    min_time: float
    min_pair: tuple[str, str]
    first_time: float | None = None  # of the verdict's event (margin violated / contact)
    first_pair: tuple[str, str] | None = None
    pairs_checked: int = 0
    states_checked: int = 0


class MissionSummary(Frozen):
    mission_id: MissionId
    verdict: Literal["completed", "failed"]
    failure: Failure | None = None
    duration: float  # simulated seconds reached
    steps: int
    states: int
    max_err_pos: float
    max_err_rot_deg: float
    base_translation: float  # m, start to end
    base_rotation_deg: float
    base_rpy_change_deg: Vec3
    circles: list[CircleClosure]
    joint_ranges: list[JointRange]
    max_momentum: FiniteFloat  # max |h| over the mission
    max_com_drift: FiniteFloat  # m
    min_sigma: float
    rate_limited_steps: int
    wall_time: float  # s
    steps_per_second: float
    collision: CollisionSummary | None = None  # when the collision service checked it
