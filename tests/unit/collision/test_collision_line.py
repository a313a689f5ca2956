"""What the collision service puts on the bus and reads from it, without pydantic: a Clearance's
bytes written by native/clearance_line.cpp (ClearanceChecker.check_line) are the serializer's
bytes for the Clearance `check` gives (the oracle), on every state of whole missions and on
random floats of every exponent; a block of states read at once (checker.configurations_of)
gives the configurations decoding each line gives."""

from __future__ import annotations

import math

import pydantic_core
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from services import native
from services.collision import checker_for
from services.collision.checker import configuration_of, configurations_of
from services.messages import Clearance, PairDistance, encode, load_mission, trusted
from services.robot import load_robot
from tests.support.collision import flown
from tests.support.paths import ROOT

MISSIONS = ROOT / "models" / "missions"


@pytest.mark.parametrize("mission, broad", [
    ("too-close", True), ("hit-carrier", True), ("hit-carrier", False)])
def test_a_missions_clearance_lines_are_the_serializers_bytes(mission, broad) -> None:
    assert native.available(), native.missing()  # built by `make install`
    spec = load_mission(MISSIONS / f"{mission}.yaml")
    robot = load_robot(spec.robot, spec.ee_frame)
    states = flown(spec, robot)
    by_objects, by_lines = checker_for(spec, robot, broad=broad), checker_for(spec, robot, broad=broad)
    assert by_objects is not None and by_lines is not None
    kinds = set()
    for s in states:
        c = by_objects.check(s)
        got = by_lines.check_line(configuration_of(s))
        assert got.line == encode(c), f"t={s.t}"
        assert (got.seq, got.t, got.in_collision) == (c.seq, c.t, c.in_collision)
        kinds.add((c.in_collision, c.below_margin))
    assert by_lines.summary() == by_objects.summary()
    assert (False, True) in kinds  # within the margin seen (and, hitting the carrier, contact)
    assert mission != "hit-carrier" or (True, True) in kinds


def test_without_the_compiled_core_the_line_is_encoded_from_the_clearance(monkeypatch) -> None:
    spec = load_mission(MISSIONS / "too-close.yaml")
    robot = load_robot(spec.robot, spec.ee_frame)
    s = flown(spec, robot)[5]
    expected = encode(checker_for(spec, robot).check(s))
    monkeypatch.setenv("FLYALONG_CORE", "python")
    assert checker_for(spec, robot).check_line(configuration_of(s)).line == expected


floats = st.one_of(st.floats(), st.sampled_from(
    [0.0, -0.0, 1e16, 1e17, 9999999999999998.0, 1e-5, 1e-6, 9.999999999999999e-5, 1e-4, 5e-324,
     1.7976931348623157e308, 123456.0, -1.5, math.inf, -math.inf, math.nan]))
points = st.lists(floats, min_size=3, max_size=3)
names = st.text(min_size=1, max_size=12)


@settings(max_examples=500, deadline=None)
@given(st.lists(st.tuples(names, names), min_size=1, max_size=4), st.data(),
       st.integers(0, 2**62), floats, st.floats(0.0, 1.0))
def test_the_writer_gives_the_serializers_bytes_for_any_numbers(pairs, data, seq, t, margin) -> None:
    nearest = data.draw(st.lists(st.tuples(st.integers(0, len(pairs) - 1), floats, points, points),
                                 min_size=1, max_size=5))
    head = b'{"mission_id":' + pydantic_core.to_json("m-1") + b',"seq":'
    got = native.clearance_line(head, seq, t, nearest, [tuple(map(pydantic_core.to_json, p)) for p in pairs],
                                margin)
    ds = [trusted(PairDistance, dict(a=pairs[k][0], b=pairs[k][1], distance=d, point_a=pa, point_b=pb))
          for k, d, pa, pb in nearest]
    m = ds[0].distance
    expected = encode(trusted(Clearance, dict(mission_id="m-1", seq=seq, t=t, min_distance=m, closest=ds[0],
                                              in_collision=m <= 0.0, below_margin=m < margin,
                                              closest_pairs=ds)))
    assert got == expected


def test_a_block_of_states_reads_as_each_decoded_line() -> None:
    spec = load_mission(MISSIONS / "hit-carrier.yaml")
    states = flown(spec, load_robot(spec.robot, spec.ee_frame))[:100]
    block = b"\n".join(encode(s) for s in states)
    got = configurations_of(block, spec.id)
    assert got == [configuration_of(s) for s in states]
    assert all(type(c.seq) is int for c in got)
    assert configurations_of(block + b"\n{}", spec.id) is None  # then each line is decoded
    assert configurations_of(block, "another-mission") is None
