"""The one definition of every Flyalong message and of its wire format (REST, Zenoh and MCAP
all use these).

Payloads are JSON (`encode`/`decode`); `json_schema(Model)` gives the schema a client uses
(`flat_json_schema(Model)`: the same, flattened for Foxglove's loader, on MCAP channels);
`Keys` is the key space and `TOPIC_MODELS` says which message each topic carries.
"""

from ._coverage import (
    CoverageSpec,
    CoverageSummary,
    CoverageVerdict,
    DetectorOverride,
    DetectorSpec,
    PlannedCoverage,
    RegionSpec,
)
from ._coverage_update import CoverageLooks, CoverageUpdate, coverage_update, update_arrays
from ._documents import MAX_DEPTH, DocumentError, Syntax, load_document
from ._errors import MissionError, failure_of
from ._flat_schema import flat_json_schema
from ._geometry import Pose, PoseInput, matrix_to_quaternion, rpy_to_matrix
from ._loading import (
    MissionFileError,
    format_validation_error,
    load_mission,
    merge_overrides,
    parse_mission,
    read_document,
)
from ._mission import (
    ApproachSegment,
    CircleSegment,
    ControlSpec,
    HoldSegment,
    InitialState,
    JointsSegment,
    LineSegment,
    MissionSpec,
    OrbitSpec,
    StowSegment,
    TargetSpec,
    Tumbling,
    WheelLimits,
)
from ._stream import (
    NO_EXTRAS,
    TERMINAL,
    Activity,
    CancelRequest,
    CatchUpFlown,
    CheckProgress,
    CircleClosure,
    Clearance,
    CollisionSummary,
    Failure,
    JointRange,
    MissionEvent,
    MissionSummary,
    PairDistance,
    Phase,
    Plan,
    PlannedCircle,
    PlannedFlyIn,
    PlannedHold,
    PlannedJoints,
    PlannedLine,
    PlannedOrbit,
    PlannedSegment,
    PlannedStow,
    PlannedTarget,
    PlannedTargetMotion,
    RobotState,
    StartState,
    Status,
    StowMotion,
    TorquePeak,
    Verdict,
    VerdictQuery,
    WheelPeak,
    acknowledges,
    mission_event,
)
from ._sweep import (
    Dispersion,
    Histogram,
    RunStatus,
    Spread,
    SweepReport,
    SweepRun,
    SweepSpec,
    SweepStatus,
    Threshold,
    WorstRun,
)
from ._trusted import trusted
from ._wire import (
    CHUNK,
    DIGEST,
    ENCODING,
    GATE_MODELS,
    MODEL_NAME,
    STREAMED,
    TOPIC_MODELS,
    TOPICS,
    DecodeError,
    Keys,
    decode,
    encode,
    instance_name,
    lines,
    messages_of,
    parse_mission_key,
)

MESSAGES = {model.__name__: model for model in TOPIC_MODELS.values()}


def json_schema(model: type) -> dict:
    """JSON schema of a message model (the same one MCAP channels and the docs carry)."""
    return model.model_json_schema()  # type: ignore[attr-defined]


__all__ = [
    "CoverageSpec", "CoverageSummary", "CoverageVerdict", "DetectorOverride", "DetectorSpec",
    "PlannedCoverage", "RegionSpec", "CoverageLooks", "CoverageUpdate", "coverage_update",
    "update_arrays",
    "NO_EXTRAS", "PlannedFlyIn", "WheelLimits", "OrbitSpec", "Tumbling", "PlannedOrbit",
    "PlannedTargetMotion",
    "DIGEST", "MODEL_NAME",
    "Dispersion", "Histogram", "RunStatus", "Spread", "SweepReport", "SweepRun", "SweepSpec",
    "SweepStatus", "Threshold", "WorstRun",
    "trusted",
    "MAX_DEPTH", "DocumentError", "Syntax", "load_document",
    "Activity", "CheckProgress", "GATE_MODELS",
    "ApproachSegment", "CHUNK", "CancelRequest", "CircleClosure", "CircleSegment", "Clearance",
    "CollisionSummary", "ControlSpec", "DecodeError", "ENCODING", "Failure", "HoldSegment",
    "InitialState", "JointRange", "JointsSegment", "Keys", "LineSegment", "MESSAGES",
    "MissionError", "MissionEvent", "MissionFileError", "MissionSpec", "MissionSummary",
    "PairDistance", "Plan", "PlannedTarget", "PlannedCircle", "PlannedHold", "PlannedJoints", "PlannedLine",
    "PlannedSegment", "PlannedStow", "Pose", "PoseInput", "RobotState", "STREAMED", "StartState",
    "Status", "StowMotion", "StowSegment", "TERMINAL",
    "acknowledges",
    "TOPICS", "TOPIC_MODELS", "TargetSpec", "TorquePeak", "WheelPeak", "CatchUpFlown", "Phase", "Verdict",
    "VerdictQuery", "decode",
    "encode", "failure_of", "lines", "messages_of",
    "flat_json_schema", "format_validation_error", "instance_name", "json_schema",
    "load_mission", "matrix_to_quaternion", "merge_overrides", "mission_event", "parse_mission",
    "parse_mission_key", "read_document",
    "rpy_to_matrix",
]
