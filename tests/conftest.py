"""Shared fixtures: the chaser, the paper mission and one full run of it (done once). What tests
share besides fixtures lives in tests/support (the paper mission's file: tests/support/paths.py,
its short version: tests/support/missions.py)."""

from __future__ import annotations

import subprocess
import sys

import pytest

from services.messages import MissionSpec, RobotState, load_mission
from services.robot import Robot, load_robot
from services.simulate import MissionResult, run_mission

# The shared builders' asserts report like a test's own (pytest rewrites only test modules and
# conftest files by itself).
pytest.register_assert_rewrite(f"{__package__}.support")

from tests.support.paths import PAPER  # noqa: E402 - after the rewrite is registered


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


@pytest.fixture(scope="session")
def paper_run(paper_spec: MissionSpec) -> MissionResult:
    """The whole paper mission (85 s at 1 kHz, the slowest thing the fast tier does), flown
    once for every test that needs it; `states` holds every state it streamed."""
    states: list[RobotState] = []
    result = run_mission(paper_spec, [states.append])
    result.states = states  # type: ignore[attr-defined]
    return result


@pytest.fixture(scope="session")
def postgres():
    """A PostgreSQL server of the test session's own (tests/support/postgres.py)."""
    from tests.support.postgres import PostgresServer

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
