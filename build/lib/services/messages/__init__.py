"""The one definition of every Flyalong message (REST, Zenoh and MCAP all use these).

Payloads are JSON; `json_schema(Model)` gives the schema a channel or a client uses.
"""

from ._geometry import Pose, PoseInput, matrix_to_quaternion, rpy_to_matrix
from ._loading import MissionFileError, load_mission, parse_mission
from ._mission import (
    ApproachSegment,
    CircleSegment,
    ControlSpec,
    HoldSegment,
    InitialState,
    JointsSegment,
    LineSegment,
    MissionSpec,
    TargetSpec,
)
from ._stream import (
    CircleClosure,
    Clearance,
    CollisionSummary,
    Failure,
    JointRange,
    MissionEvent,
    MissionSummary,
    PairDistance,
    Plan,
    PlannedCircle,
    PlannedHold,
    PlannedJoints,
    PlannedLine,
    RobotState,
)

MESSAGES = {
    "MissionSpec": MissionSpec,
    "Plan": Plan,
    "RobotState": RobotState,
    "MissionEvent": MissionEvent,
    "Clearance": Clearance,
    "CollisionSummary": CollisionSummary,
    "MissionSummary": MissionSummary,
}


def json_schema(model: type) -> dict:
    """JSON schema of a message model (the same one MCAP channels and the docs carry)."""
    return model.model_json_schema()  # type: ignore[attr-defined]


__all__ = [
    "MESSAGES", "ApproachSegment", "CircleClosure", "CircleSegment", "Clearance",
    "CollisionSummary", "ControlSpec", "Failure", "HoldSegment", "InitialState", "JointRange",
    "JointsSegment", "LineSegment", "MissionEvent", "MissionFileError", "MissionSpec",
    "MissionSummary", "PairDistance", "Plan", "PlannedCircle", "PlannedHold", "PlannedJoints",
    "PlannedLine", "Pose", "PoseInput", "RobotState", "TargetSpec", "json_schema",
    "load_mission", "matrix_to_quaternion", "parse_mission", "rpy_to_matrix",
]
