"""What a POST /missions body becomes: a MissionSpec, from JSON, YAML or a preset with
overrides, with every bad field named as the CLI names it. Pure: no I/O (presets are passed in).
"""

from __future__ import annotations

import hashlib
import json
import math
import re
import secrets
from collections.abc import Callable
from dataclasses import dataclass

from pydantic import ValidationError

from services.messages import (
    DocumentError,
    MissionError,
    MissionSpec,
    Syntax,
    format_validation_error,
    load_document,
    merge_overrides,
)
from services.messages.segments import planned_duration
from services.planner.limits import Limits
from services.robot import RobotModelError, load_robot

ID_STEM = re.compile(r"[^a-z0-9-]+")


@dataclass(frozen=True)
class FieldError:
    field: str
    message: str


class SubmissionError(ValueError):
    """A body that is no mission; `errors` name each bad field."""

    def __init__(self, detail: str, errors: list[FieldError] | None = None,
                 kind: str = "validation") -> None:
        super().__init__(detail)
        self.detail = detail
        self.errors = errors or []
        self.kind = kind


@dataclass(frozen=True)
class Submission:
    spec: MissionSpec
    request_hash: str  # of the body as sent (Idempotency-Key compares these)
    generated_id: bool


def canonical(data: object) -> bytes:
    return json.dumps(data, sort_keys=True, separators=(",", ":"), allow_nan=True).encode()


def digest(data: object) -> str:
    return hashlib.sha256(canonical(data)).hexdigest()


def spec_hash(spec: MissionSpec) -> str:
    return hashlib.sha256(spec.model_dump_json().encode()).hexdigest()


def spec_document(spec: MissionSpec) -> dict:
    """The spec as stored and served: its wire JSON (inf as "Infinity", which JSONB accepts)."""
    return json.loads(spec.model_dump_json())


def stored_form(spec: MissionSpec) -> tuple[str, dict]:
    """(spec_hash, spec_document) from one serialization."""
    wire = spec.model_dump_json()
    return hashlib.sha256(wire.encode()).hexdigest(), json.loads(wire)


YAML_TYPES = ("application/yaml", "application/x-yaml", "text/yaml", "text/x-yaml")


def read_body(raw: bytes, content_type: str | None) -> object:
    media = (content_type or "application/json").split(";")[0].strip().lower()
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as err:
        raise SubmissionError(f"the body is not UTF-8 text: {err}", kind="malformed") from None
    if media in YAML_TYPES:
        syntax: Syntax = "yaml"
    elif media == "application/json" or media.endswith("+json"):
        syntax = "json"
    else:
        raise SubmissionError(f"cannot read a mission from {media!r}: send application/json or "
                              "application/yaml", kind="media-type")
    try:
        return load_document(text, syntax)
    except DocumentError as err:
        raise SubmissionError(err.detail, [FieldError(err.field, err.message)],
                              kind="malformed") from None



def new_id(stem: str) -> str:
    stem = ID_STEM.sub("-", stem.lower()).strip("-")[:40] or "mission"
    if not stem[0].isalnum():
        stem = "m" + stem
    return f"{stem}-{secrets.token_hex(4)}"


merge = merge_overrides  # a preset and its overrides (POST /missions)


def validation_errors(err: ValidationError, root: str = "") -> list[FieldError]:
    out = []
    for line in format_validation_error(err):
        field, _, message = line.partition(": ")
        if root:
            field = root if field == "(top level)" else f"{root}.{field}"
        out.append(FieldError(field, message))
    return out


def resolve(data: object, presets: Callable[[str], dict | None],
            make_id: Callable[[str], str] = new_id) -> Submission:
    """A MissionSpec from a parsed body: a spec (its `id` may be left out: one is made), or
    {"preset": NAME, "overrides": {...}} (a fresh id unless the overrides give one)."""
    if data is None:
        raise SubmissionError("the body is empty: send a MissionSpec or {\"preset\": NAME}")
    if not isinstance(data, dict):
        raise SubmissionError(f"a mission is a mapping of fields, got {type(data).__name__}",
                              [FieldError("(top level)", "Input should be a valid dictionary")])
    request = digest(data)
    if "preset" in data:
        extra = sorted(set(data) - {"preset", "overrides"})
        if extra:
            raise SubmissionError(f"{extra[0]}: Extra inputs are not permitted (a preset takes "
                                  "only preset and overrides)",
                                  [FieldError(k, "Extra inputs are not permitted") for k in extra])
        name, overrides = data["preset"], data.get("overrides", {})
        overrides = {} if overrides is None else overrides
        if not isinstance(name, str):
            raise SubmissionError("preset: Input should be a valid string",
                                  [FieldError("preset", "Input should be a valid string")])
        if not isinstance(overrides, dict):
            raise SubmissionError("overrides: Input should be a valid dictionary",
                                  [FieldError("overrides", "Input should be a valid dictionary")])
        base = presets(name)
        if base is None:
            raise SubmissionError(f"preset: no preset named {name!r}",
                                  [FieldError("preset", f"no preset named {name!r}")])
        doc = merge(base, overrides)
        generated = "id" not in overrides
        if generated:
            doc["id"] = make_id(name)
        root = "overrides"
    else:
        doc = dict(data)
        generated = "id" not in doc
        if generated:
            doc["id"] = make_id("mission")
        root = ""
    try:
        spec = MissionSpec.model_validate(doc)
    except ValidationError as err:
        errors = validation_errors(err, root)
        raise SubmissionError("; ".join(f"{e.field}: {e.message}" for e in errors), errors) from None
    return Submission(spec, request, generated)


@dataclass(frozen=True)
class Work:
    duration: float  # s simulated, at most
    steps: int  # control steps
    states: int  # states published


def work(spec: MissionSpec) -> Work:
    total = planned_duration(spec.trajectory)
    return Work(total, math.ceil(total * spec.control.rate_hz), math.ceil(total * spec.state_rate_hz))


def needs_robot(spec: MissionSpec) -> bool:
    """check_robot has the robot's model to look at (a stow, an attitude control)."""
    return any(seg.type in ("stow", "restabilize") or getattr(seg, "attitude", "off") != "off"
               for seg in spec.trajectory)


def check_robot(spec: MissionSpec) -> None:
    """What a mission asks of its robot that the model can answer at the door, refused with 422
    rather than accepted and then failed: a stow needs the SRDF's `stowed` state, an attitude
    control (hold, slew, a restabilize) reaction wheels, and a restabilize comes last. A robot
    that does not load is left to the planner, which fails the mission naming it."""
    trajectory = spec.trajectory
    for i, seg in enumerate(trajectory[:-1]):
        if seg.type == "restabilize":
            _refuse(f"trajectory[{i}]", "a restabilize ends the mission (it ends when the carrier "
                    "has settled): it must be the trajectory's last segment")
    stows = [i for i, seg in enumerate(trajectory) if seg.type == "stow"]
    controlled = [(f"trajectory[{i}]" if seg.type == "restabilize" else f"trajectory[{i}].attitude",
                   "slew" if seg.type == "restabilize" else seg.attitude)
                  for i, seg in enumerate(trajectory)
                  if seg.type == "restabilize" or getattr(seg, "attitude", "off") != "off"]
    if not stows and not controlled:
        return
    try:
        robot = load_robot(spec.robot, spec.ee_frame)
    except RobotModelError:
        return
    if stows and robot.stowed is None:
        _refuse(f"trajectory[{stows[0]}]", f"robot {spec.robot!r} has no SRDF group_state "
                "'stowed' (its <robot>.srdf names none): nothing to stow to")
    if controlled and robot.nw == 0:
        field, mode = controlled[0]
        _refuse(field, f"{mode!r} needs reaction wheels, and robot {spec.robot!r} has none "
                "(continuous joints wheel1..wheelK of its carrier)")


def _refuse(field: str, message: str) -> None:
    raise SubmissionError(f"{field}: {message}", [FieldError(field, message)])


def check_work(spec: MissionSpec, limits: Limits) -> None:
    """The planner's bounds on one mission's work (FLYALONG_MAX_STEPS / FLYALONG_MAX_STATES),
    checked at the door: refused with 422 rather than accepted and then failed."""
    try:
        limits.check_spec(spec)
    except MissionError as err:
        field, _, message = err.detail.partition(": ")
        raise SubmissionError(err.detail, [FieldError(field, message)], kind="too-large") from None
