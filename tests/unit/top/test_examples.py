"""Every example in examples/ runs for real, as a user would run it, against a live system."""

from __future__ import annotations

import sys

import pytest

from tests.support.paths import ROOT
from tests.support.system import Running, System


@pytest.mark.system
def test_subscribe_example_follows_a_live_mission(tmp_path):
    import yaml

    from tests.support.paths import PAPER
    system = System()
    system.start()
    try:
        example = Running([sys.executable, str(ROOT / "examples" / "subscribe.py"), "--count", "50",
                           "--timeout", "60"], system.env)
        try:
            example.out.wait_for("subscribed to ", 30)  # (the submit's start-up outlasts gossip)
            data = yaml.safe_load(PAPER.read_text())
            data["id"] = "example-run"
            data["trajectory"][0]["duration"] = 8.0
            data["trajectory"][1]["duration"] = 16.0
            data["trajectory"][2]["duration"] = 0.5
            p = tmp_path / "m.yaml"
            p.write_text(yaml.safe_dump(data))
            r = system.run("submit", str(p), "--rtf", "inf")
            assert r.returncode == 0, r.stdout + r.stderr
            out = example.wait(timeout=60)
        finally:
            example.stop()
    finally:
        system.stop()
    assert example.proc.returncode == 0, out
    assert "event example-run accepted" in out and "event example-run running" in out
    assert out.count("state example-run t=") == 50


def test_schema_files_are_current(tmp_path):
    from services.messages.__main__ import write_schemas

    for fresh in write_schemas(tmp_path):
        committed = ROOT / "docs" / "schemas" / fresh.name
        assert committed.read_text() == fresh.read_text(), "run python -m services.messages docs/schemas"



def test_message_tables_in_the_docs_are_current():
    from services.messages.__main__ import DOC, with_message_tables

    text = DOC.read_text()
    assert with_message_tables(text) == text, "run python -m services.messages"
