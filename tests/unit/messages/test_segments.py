"""services/messages/segments: one home a kind, one registry, one duration bound."""

from __future__ import annotations

import typing

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from services.messages import MissionSpec, Plan
from services.messages.segments import (
    KINDS,
    PARTS,
    PlannedSegment,
    Segment,
    _check_registry,
    planned_duration,
)
from services.planner import build_plan


def _members(annotated) -> set[type]:
    return set(typing.get_args(typing.get_args(annotated)[0]))


def test_the_registry_is_the_one_list_of_kinds() -> None:
    _check_registry()
    assert _members(Segment) == {k.spec for k in KINDS.values()}
    assert _members(PlannedSegment) == {p for k in KINDS.values() for p in k.planned}
    # Every planned type has its evaluator, and MissionSpec / Plan hold exactly these.
    assert set(PARTS) == {p.model_fields["type"].annotation.__args__[0]
                          for k in KINDS.values() for p in k.planned}
    trajectory = MissionSpec.model_fields["trajectory"].annotation
    assert typing.get_args(trajectory)[0] is Segment
    assert typing.get_args(Plan.model_fields["segments"].annotation)[0] is PlannedSegment


@pytest.mark.parametrize("name", sorted(KINDS))
def test_each_kind_names_itself_and_gives_a_valid_new_segment(name: str) -> None:
    kind = KINDS[name]
    assert kind.spec.model_fields["type"].annotation.__args__ == (name,)
    assert kind.new["type"] == name
    fields = set(kind.spec.model_fields)
    assert set(kind.hints) <= fields, set(kind.hints) - fields
    for hint in kind.hints.values():
        assert set(hint) <= {"label", "unit", "placeholder", "hint", "widget"}
    if name != "joints":  # a joint path's waypoints are the mission's joints (the dashboard's)
        kind.spec.model_validate(kind.new)
        assert kind.bound(kind.spec.model_validate(kind.new)) > 0


def _paper_with(paper_spec: MissionSpec, approach: dict, hold: float) -> MissionSpec:
    data = paper_spec.model_dump(exclude_none=True)
    data["trajectory"][0] = {"type": "approach", **approach}
    data["trajectory"][1]["duration"] = 2.0
    data["trajectory"][2]["duration"] = hold
    data["control"]["rate_hz"] = 100.0
    data["state_rate_hz"] = 50.0
    return MissionSpec.model_validate(data)


@settings(max_examples=8, deadline=None)
@given(duration=st.floats(0.5, 30.0), hold=st.floats(0.1, 5.0))
def test_the_bound_is_the_planned_duration_when_durations_are_given(chaser, paper_spec,
                                                                   duration: float, hold: float) -> None:
    spec = _paper_with(paper_spec, {"duration": duration}, hold)
    plan = build_plan(spec, chaser)
    # Segment boundaries are snapped to the control grid (an approach's), nothing more.
    assert abs(planned_duration(spec.trajectory) - plan.duration) <= 0.5 / spec.control.rate_hz + 1e-9


@pytest.mark.parametrize("max_speed", [0.02, 0.08, 0.5])
def test_an_approach_without_a_duration_is_bounded_above(chaser, paper_spec, max_speed: float) -> None:
    spec = _paper_with(paper_spec, {"max_speed": max_speed}, 1.0)
    plan = build_plan(spec, chaser)
    assert planned_duration(spec.trajectory) >= plan.duration


def test_a_joint_path_counts_every_waypoint(paper_spec) -> None:
    data = paper_spec.model_dump(exclude_none=True)
    data["trajectory"] = [{"type": "joints", "unit": "deg", "duration": 3.0,
                           "waypoints": [[175, -40, -120, 0, 240, 5], [170, -40, -120, 0, 240, 5]]},
                          {"type": "hold", "duration": 1.5}]
    spec = MissionSpec.model_validate(data)
    assert planned_duration(spec.trajectory) == 7.5
