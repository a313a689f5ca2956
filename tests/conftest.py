"""Shared fixtures: the chaser, the paper mission and one full run of it (done once)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from services.messages import MissionSpec, RobotState, load_mission
from services.robot import Robot, load_robot
from services.simulate import MissionResult, run_mission

# The shared builders' asserts report like a test's own (pytest rewrites only test modules and
# conftest files by itself).
pytest.register_assert_rewrite(f"{__package__}.support")

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "models" / "missions" / "paper-circle.yaml"
PAPER_JOINTS_DEG = (175.0, -40.0, -120.0, 0.0, 240.0, 5.0)
PAPER_EE_POSITION = (2.18, -0.15, 0.88)
PAPER_EE_RPY = (-3.09, -0.52, -2.95)


@pytest.fixture(autouse=True)
def _only_system_tests_start_processes(request: pytest.FixtureRequest,
                                       monkeypatch: pytest.MonkeyPatch) -> None:
    """The tiers are checked, not hoped for: a test without the `system` mark that starts a
    process or opens a Zenoh session fails, naming the mark it needs (README, Tests)."""
    if request.node.get_closest_marker("system") is not None:
        return

    def refuse(*_args: object, **_kwargs: object) -> None:
        raise AssertionError(f"{request.node.nodeid} starts a process or opens a Zenoh session: "
                             "mark it `system`")

    monkeypatch.setattr(subprocess, "Popen", refuse)  # subprocess.run and friends too
    zenoh = sys.modules.get("zenoh")  # not imported here: a pure core must not need it
    if zenoh is not None:
        monkeypatch.setattr(zenoh, "open", refuse)


@pytest.fixture(scope="session")
def chaser() -> Robot:
    return load_robot("chaser")


@pytest.fixture(scope="session")
def paper_spec() -> MissionSpec:
    return load_mission(PAPER)


def short_paper(spec: MissionSpec, rate_hz: float = 500.0) -> MissionSpec:
    """The paper mission with shorter segments and a slower control rate: a fast test run."""
    data = spec.model_dump(exclude_none=True)
    data["id"] = "paper-short"
    data["trajectory"][0]["duration"] = 8.0
    data["trajectory"][1]["duration"] = 16.0
    data["trajectory"][2]["duration"] = 0.5
    data["control"]["rate_hz"] = rate_hz
    data["state_rate_hz"] = 50.0
    return MissionSpec.model_validate(data)


def record_mission(spec: MissionSpec, path: Path) -> Path:
    """`path`: the mission's recording as `flyalong simulate` writes it (in process)."""
    from services.recorder import open_recording

    rec = open_recording(path)
    try:
        run_mission(spec, observers=[rec])
    finally:
        rec.close()
    return path


@pytest.fixture(scope="session")
def paper_run(paper_spec: MissionSpec) -> MissionResult:
    """The whole paper mission (85 s at 1 kHz, the slowest thing the fast tier does), flown
    once for every test that needs it; `states` holds every state it streamed."""
    states: list[RobotState] = []
    result = run_mission(paper_spec, [states.append])
    result.states = states  # type: ignore[attr-defined]
    return result


def configuration(robot: Robot, base_pos, base_quat, q) -> np.ndarray:
    return np.concatenate([np.asarray(base_pos), np.asarray(base_quat), np.asarray(q)])



@pytest.fixture(scope="session")
def postgres():
    """A PostgreSQL server of the test session's own (tests/postgres.py)."""
    from .postgres import PostgresServer

    try:
        server = PostgresServer().start()
    except RuntimeError as err:
        pytest.fail(str(err))
    yield server
    server.stop()


@pytest.fixture(params=["sqlite", "postgresql"])
def database_url(request, tmp_path) -> str:
    """A fresh database of each kind the API runs on."""
    if request.param == "sqlite":
        return f"sqlite:///{tmp_path / 'api.db'}"
    return request.getfixturevalue("postgres").new_database()
