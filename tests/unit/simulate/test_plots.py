"""write_plots: the four PNGs exist, are real images, and depend on the mission's data."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from matplotlib.image import imread

from services.kinematics import Simulation, unchecked
from services.messages import MissionSummary, Plan, parse_mission
from services.planner import build_plan
from services.robot import load_robot
from services.simulate.plots import write_plots
from services.simulate.trace import Trace

PAPER = Path(__file__).resolve().parents[3] / "models" / "missions" / "paper-circle.yaml"
NAMES = ["joints.png", "base_drift.png", "tracking.png", "path.png", "torques.png"]
Mission = tuple[Trace, Plan, MissionSummary]


def short_mission(radius: float) -> Mission:
    """The paper mission, shortened (8 s approach, 16 s circle, 0.5 s hold) and coarser in
    time (200 Hz control, 50 Hz states) so the test stays fast; `radius` changes the circle so
    the plots must change. Not shorter: a 2 s approach or a 4-12 s circle of 0.35 m moves the
    probe fast enough that the tracking error passes the 10 mm bound and the mission fails,
    at any control rate."""
    data = yaml.safe_load(PAPER.read_text())
    approach, circle, hold = data["trajectory"]
    approach["duration"] = 8.0
    circle["duration"] = 16.0
    circle["radius"] = radius
    hold["duration"] = 0.5
    data["control"]["rate_hz"] = 200
    data["state_rate_hz"] = 50
    spec = parse_mission(data, "short paper mission")
    robot = load_robot(spec.robot, spec.ee_frame)
    plan = build_plan(spec, robot)
    sim = Simulation(plan, robot)
    trace = Trace(robot.joint_names)
    for s in sim.states():
        trace.add(s)
    return trace, plan, sim.summary(unchecked(spec.safety_clearance, "not checked here"))


@pytest.fixture(scope="module")
def missions() -> list[Mission]:
    """Two missions that differ only in the circle's radius."""
    out = [short_mission(radius) for radius in (0.35, 0.2)]
    for _, _, summary in out:
        assert summary.status == "completed", summary.failure
    return out


@pytest.fixture(scope="module")
def plots(missions: list[Mission],
          tmp_path_factory: pytest.TempPathFactory) -> tuple[list[Path], list[Path]]:
    a, b = (write_plots(*m, tmp_path_factory.mktemp("plots")) for m in missions)
    return a, b


def test_writes_the_five_pngs(plots: tuple[list[Path], list[Path]]) -> None:
    paths, _ = plots
    assert [p.name for p in paths] == NAMES
    for p in paths:
        data = p.read_bytes()
        assert data.startswith(b"\x89PNG\r\n\x1a\n"), p
        assert len(data) > 10_000, f"{p.name} is only {len(data)} bytes"
        image = imread(p)
        assert image.ndim == 3 and min(image.shape[:2]) > 300, (p.name, image.shape)


def test_joint_plot_depends_on_the_mission(plots: tuple[list[Path], list[Path]]) -> None:
    a, b = (imread(paths[0]) for paths in plots)
    assert a.shape == b.shape  # same layout ...
    assert not np.array_equal(a, b)  # ... different curves


def test_empty_trace_is_refused(missions: list[Mission], tmp_path: Path) -> None:
    trace, plan, summary = missions[0]
    with pytest.raises(ValueError, match="no states"):
        write_plots(Trace(trace.joint_names), plan, summary, tmp_path)
