"""Every message type round-trips through its JSON wire format, for any valid message:
decode(encode(m)) == m, and encode is stable (encode(decode(b)) == b), inf and NaN included
where a field allows them (realtime_factor: inf, "as fast as possible").

The messages are drawn from the models themselves: each field's type and constraints (bounds,
lengths, patterns, finite or not) give its strategy, so a new message or field is covered
without a line here, unless it brings a validator of its own: then `VALIDATED` (a field's),
`MODELS` or `REPAIRS` (a model's) says how to draw valid ones; a field validator it does not
know is an error, a model validator it does not know costs rejected draws."""

from __future__ import annotations

import math
import types
from collections.abc import Callable
from typing import Annotated, Any, Literal, Union, get_args, get_origin

import annotated_types as at
import numpy as np
import pytest
from hypothesis import HealthCheck, find, given, settings
from hypothesis import strategies as st
from hypothesis.errors import NoSuchExample
from pydantic import AfterValidator, BaseModel, ValidationError
from pydantic.fields import FieldInfo

from services.messages import (
    MESSAGES,
    InitialState,
    MissionSpec,
    PoseInput,
    RobotState,
    decode,
    encode,
    load_mission,
    rpy_to_matrix,
)
from services.messages._geometry import _unit_quaternion
from tests.support.paths import PAPER

MAX_LIST = 2  # list length where the model sets no bound, and
MAX_TEXT = 8  # string length: small messages, many of them (a MissionSpec is already large)


def unit_quaternions() -> st.SearchStrategy[list[float]]:
    return st.lists(st.floats(-1.0, 1.0), min_size=4, max_size=4).filter(
        lambda q: math.fsum(x * x for x in q) > 1e-6).map(
        lambda q: [x / math.sqrt(math.fsum(y * y for y in q)) for x in q]).filter(
        lambda q: abs(math.sqrt(math.fsum(x * x for x in q)) - 1.0) <= 1e-6)


def rotations() -> st.SearchStrategy[list[list[float]]]:
    angles = st.lists(st.floats(-math.pi, math.pi), min_size=3, max_size=3)
    return angles.map(lambda rpy: rpy_to_matrix(rpy).tolist())


def pose_inputs() -> st.SearchStrategy[PoseInput]:
    """A PoseInput gives its orientation at most one way (its own validator)."""
    position = st.lists(st.floats(-1e6, 1e6), min_size=3, max_size=3)
    vec3 = st.lists(st.floats(-10.0, 10.0), min_size=3, max_size=3)
    orientation = st.one_of(st.just({}), vec3.map(lambda v: {"rpy": v}),
                            vec3.map(lambda v: {"rpy_deg": v}),
                            unit_quaternions().map(lambda q: {"quaternion": q}),
                            rotations().map(lambda r: {"rotation": r}))
    return st.builds(lambda p, o: PoseInput(position=p, **o), position, orientation)


def initial_states() -> st.SearchStrategy[InitialState]:
    """An InitialState gives its joints exactly one way (its own validator)."""
    joints = st.lists(st.floats(-10.0, 10.0), max_size=MAX_LIST)
    unit = st.sampled_from(["joints", "joints_deg"])
    return st.builds(lambda j, u, b: InitialState(**{u: j}, base=b), joints, unit, pose_inputs())


# What a type alone does not say is valid: strategies by validator and by model, and repairs
# of a model's drawn fields (rather than most draws thrown away).
VALIDATED: dict[Any, st.SearchStrategy] = {_unit_quaternion: unit_quaternions()}
MODELS: dict[type, st.SearchStrategy] = {PoseInput: pose_inputs(), InitialState: initial_states()}
REPAIRS: dict[type, Callable[[dict], dict]] = {
    MissionSpec: lambda f: {**f, "state_rate_hz": min(f["state_rate_hz"], f["control"].rate_hz)},
}


def floats(metadata: list) -> st.SearchStrategy[float]:
    lo = hi = None
    exclude_lo = exclude_hi = False
    finite = False
    for m in metadata:
        if isinstance(m, at.Gt):
            lo, exclude_lo = float(m.gt), True
        elif isinstance(m, at.Ge):
            lo = float(m.ge)
        elif isinstance(m, at.Lt):
            hi, exclude_hi = float(m.lt), True
        elif isinstance(m, at.Le):
            hi = float(m.le)
        elif getattr(m, "allow_inf_nan", None) is False:
            finite = True
    numbers = st.floats(min_value=lo, max_value=hi, exclude_min=exclude_lo, exclude_max=exclude_hi,
                        allow_nan=False, allow_infinity=False)
    # Where the model allows them, inf (above no bound), -inf and NaN (below none): a quarter
    # of the draws, so that every example run meets them, not one in a hundred.
    special = [] if finite else [x for x, ok in ((math.inf, hi is None), (-math.inf, lo is None),
                                                 (math.nan, lo is None and hi is None)) if ok]
    return st.one_of(numbers, numbers, numbers, st.sampled_from(special)) if special else numbers


def strategy(tp: Any, metadata: list, where: str) -> st.SearchStrategy:
    """A strategy for values of type `tp` under pydantic `metadata` (constraints)."""
    if get_origin(tp) is Annotated:
        inner, *extra = get_args(tp)
        more = []
        for e in extra:
            more += e.metadata if isinstance(e, FieldInfo) else [e]
        return strategy(inner, [*more, *metadata], where)
    for m in metadata:
        if isinstance(m, AfterValidator):
            if m.func not in VALIDATED:
                raise TypeError(f"{where}: validator {m.func.__qualname__} has no strategy in VALIDATED")
            return VALIDATED[m.func]
    origin, args = get_origin(tp), get_args(tp)
    if origin in (Union, types.UnionType):
        return st.one_of(*(strategy(a, metadata, where) for a in args))
    if origin is Literal:
        return st.sampled_from(args)
    if tp is type(None):
        return st.none()
    if isinstance(tp, type) and issubclass(tp, BaseModel):
        return messages(tp)
    if tp is bool:
        return st.booleans()
    if tp is int:  # unbounded unless the field says (JSON numbers are, and Python's ints)
        lo = next((m.ge for m in metadata if isinstance(m, at.Ge)), None)
        hi = next((m.le for m in metadata if isinstance(m, at.Le)), None)
        return st.integers(min_value=lo, max_value=hi)
    if tp is float:
        return floats(metadata)
    if tp is str:
        pattern = next((m.pattern for m in metadata if getattr(m, "pattern", None)), None)
        return st.from_regex(pattern, fullmatch=True) if pattern else st.text(max_size=MAX_TEXT)
    if origin is list:
        lo = next((m.min_length for m in metadata if isinstance(m, at.MinLen)), 0)
        hi = next((m.max_length for m in metadata if isinstance(m, at.MaxLen)), max(lo, MAX_LIST))
        return st.lists(strategy(args[0], [], f"{where}[]"), min_size=lo, max_size=hi)
    if origin is tuple:
        return st.tuples(*(strategy(a, [], f"{where}[]") for a in args))
    raise TypeError(f"{where}: no strategy for {tp!r}; add it to tests/unit/messages/test_wire.py")


def valid(model: type[BaseModel], fields: dict) -> BaseModel | None:
    """The message, or None where the model's own validators refuse the combination."""
    try:
        return model.model_validate(REPAIRS.get(model, dict)(fields))
    except ValidationError:
        return None


def messages(model: type[BaseModel]) -> st.SearchStrategy[BaseModel]:
    if model in MODELS:
        return MODELS[model]
    fields = {name: strategy(info.annotation, list(info.metadata), f"{model.__name__}.{name}")
              for name, info in model.model_fields.items()}
    return st.fixed_dictionaries(fields).map(lambda f: valid(model, f)).filter(
        lambda m: m is not None)


def same(a: Any, b: Any) -> bool:
    """Equal, NaN equal to NaN (a NaN is not equal to itself; on the wire it is "NaN")."""
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, list | tuple) and isinstance(b, list | tuple):
        return type(a) is type(b) and len(a) == len(b) and all(map(same, a, b))
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return type(a) is type(b) and a == b


@pytest.mark.parametrize("name", sorted(MESSAGES))
def test_every_message_round_trips_through_json(name: str):
    model = MESSAGES[name]

    @settings(max_examples=40, deadline=None,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
    @given(messages(model))
    def round_trip(message: BaseModel) -> None:
        wire = encode(message)
        back = decode(model, wire)
        assert type(back) is model
        assert back == message or same(back.model_dump(), message.model_dump())
        assert encode(back) == wire  # stable: the same bytes again

    round_trip()


def test_infinite_realtime_factor_travels_as_infinity():
    spec = MissionSpec.model_validate({**load_mission(PAPER).model_dump(), "realtime_factor": math.inf})
    wire = encode(spec)
    assert b'"realtime_factor":"Infinity"' in wire  # JSON has no inf: the string, read back
    back = decode(MissionSpec, wire)
    assert back.realtime_factor == math.inf and back == spec and encode(back) == wire


def test_the_strategies_reach_the_corners_they_claim():
    """The generator is no tautology: it yields inf where a field allows it (realtime_factor),
    NaN and inf in plain floats, every way of giving a PoseInput's orientation."""
    def field(model: type[BaseModel], name: str) -> st.SearchStrategy:
        info = model.model_fields[name]
        return strategy(info.annotation, list(info.metadata), f"{model.__name__}.{name}")

    quick = settings(database=None, max_examples=300)
    assert find(field(MissionSpec, "realtime_factor"), math.isinf, settings=quick) == math.inf
    assert math.isnan(find(field(RobotState, "t"), math.isnan, settings=quick))
    assert find(field(RobotState, "t"), math.isinf, settings=quick) in (math.inf, -math.inf)
    with pytest.raises(NoSuchExample):  # where the model says finite, never
        find(field(MissionSpec, "state_rate_hz"), lambda x: not math.isfinite(x), settings=quick)
    forms: set[str] = set()

    # Derandomized: whether 100 draws reach every form is then the same in every run (a random
    # run once drew no quaternion at all)
    @settings(database=None, max_examples=100, deadline=None, derandomize=True)
    @given(pose_inputs())
    def orientations(pose: PoseInput) -> None:
        forms.update(k for k in ("rpy", "rpy_deg", "quaternion", "rotation") if getattr(pose, k))
        assert abs(np.linalg.norm(pose.to_pose().quaternion) - 1.0) < 1e-9

    orientations()
    assert forms == {"rpy", "rpy_deg", "quaternion", "rotation"}
