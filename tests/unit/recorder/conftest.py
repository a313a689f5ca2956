"""The recorder tests' fixture: the short paper mission recorded once, for every module here."""

from __future__ import annotations

import pytest

from services.recorder import open_recording
from services.simulate import run_mission
from tests.support.missions import short_paper
from tests.support.recorder import Collect


@pytest.fixture(scope="package")
def recorded(tmp_path_factory, paper_spec):
    """The short paper mission run once in process, recorded by `open_recording` (what
    `flyalong simulate` does), with every emitted message collected beside it."""
    spec = short_paper(paper_spec)
    path = tmp_path_factory.mktemp("rec") / f"{spec.id}.mcap"
    recording, seen = open_recording(path), Collect()
    try:
        result = run_mission(spec, observers=[recording, seen])
    finally:
        recording.close()
    assert result.summary.status == "completed"
    return spec, path, seen.messages
