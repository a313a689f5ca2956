"""flyalong simulate's two paths (services.simulate.pipeline): the states and Clearances as
lines (fly_lines: the compiled loop's and the compiled check's bytes, the path `flyalong
simulate` flies) and as message objects (fly: a state sink asks for the RobotStates) write the
same files: states.csv byte for byte, every message of the recording (the mission's topics and
the Foxglove channels, its clock held still) with the same log times, the same summary and the
same trace; on the short paper mission with its coverage, on a mission that ends in contact,
and on a robot with reaction wheels."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from services import native
from services.messages import MissionSpec, load_mission
from services.simulate import pipeline
from services.simulate.pipeline import MissionResult, simulate_to
from tests.support.missions import same, short_four_phases, short_paper
from tests.support.paths import PAPER, ROOT

MISSIONS = ROOT / "models" / "missions"


def recorded(out: Path, mission_id: str) -> list[tuple[str, int, bytes]]:
    """(topic, log time, bytes) of every message of the recording but the summary's (it holds
    the run's wall time)."""
    with open(out / f"{mission_id}.mcap", "rb") as f:
        return [(ch.topic, m.log_time, m.data) for _, ch, m in make_reader(f).iter_messages()
                if not ch.topic.endswith("/summary")]


def both(spec: MissionSpec, tmp_path: Path, monkeypatch) -> tuple[MissionResult, MissionResult]:
    """The mission written on the lines' path, then on the objects' path, the clock still."""
    monkeypatch.setattr(time, "time_ns", lambda: 1_800_000_000_000_000_000)
    monkeypatch.setattr(time, "time", lambda: 1_800_000_000.0)
    flown = []
    real = pipeline.fly_lines

    def fly_lines(*args, **kwargs):
        flown.append(args[0])
        return real(*args, **kwargs)

    monkeypatch.setattr(pipeline, "fly_lines", fly_lines)
    lines = simulate_to(spec, tmp_path / "lines", plots=False)
    objects = simulate_to(spec, tmp_path / "objects", plots=False, sinks=[lambda _s: None])
    # The compiled core flies the lines; the Python core (FLYALONG_CORE=python) the objects.
    assert len(flown) == (1 if native.available() else 0)
    return lines, objects


def assert_same_files(spec: MissionSpec, tmp_path: Path, lines: MissionResult,
                      objects: MissionResult) -> None:
    a, b = tmp_path / "lines", tmp_path / "objects"
    assert lines.written == objects.written
    assert (a / "states.csv").read_bytes() == (b / "states.csv").read_bytes()
    got, expected = recorded(a, spec.id), recorded(b, spec.id)
    assert len(got) == len(expected) > 0
    for x, y in zip(got, expected, strict=True):
        assert x == y
    same(lines.summary, objects.summary)
    for name, value in vars(objects.trace).items():
        if name != "joint_names":
            np.testing.assert_array_equal(np.array(getattr(lines.trace, name), dtype=object
                                                   if name == "segment" else float),
                                          np.array(value, dtype=object if name == "segment"
                                                   else float), err_msg=name)


def test_the_short_paper_mission_with_its_coverage(tmp_path: Path, monkeypatch) -> None:
    spec = short_paper(load_mission(PAPER))
    assert spec.coverage is not None
    lines, objects = both(spec, tmp_path, monkeypatch)
    assert lines.summary.status == "completed" and lines.summary.verdict == "safe"
    assert lines.summary.coverage is not None and lines.summary.states == len(lines.trace.t)
    assert len(lines.trace.clearance) == lines.summary.states  # every state checked
    assert_same_files(spec, tmp_path, lines, objects)


def test_a_mission_that_ends_in_contact(tmp_path: Path, monkeypatch) -> None:
    spec = load_mission(MISSIONS / "hit-carrier.yaml")
    lines, objects = both(spec, tmp_path, monkeypatch)
    assert lines.summary.verdict == "collision"
    assert lines.trace.clearance[-1] <= 0.0 < lines.trace.clearance[-2]  # stopped at the first
    assert lines.summary.duration == pytest.approx(lines.trace.t[-1])
    assert_same_files(spec, tmp_path, lines, objects)


def test_a_robot_with_reaction_wheels(tmp_path: Path, monkeypatch) -> None:
    spec = short_four_phases(load_mission(MISSIONS / "paper-four-phases.yaml"))
    lines, objects = both(spec, tmp_path, monkeypatch)
    assert lines.trace.wheel_rates and len(lines.trace.wheel_rates) == len(lines.trace.t)
    assert_same_files(spec, tmp_path, lines, objects)
