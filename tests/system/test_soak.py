"""A short soak (bench/soak.py, run as a user runs it): a warm-up round of 50 missions, then 50
in flight for half a minute through the whole system (plus draining): none lost, none
`unchecked` for lag (the gate's back-pressure: the kinematics flies no faster than the check),
each mission's verdict the one the same mission gets in process, no service restarted, memory
flat: each process's at rest after the warm-up against at rest at the end."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from tests.support.paths import ROOT

pytestmark = [pytest.mark.soak, pytest.mark.system]


def test_fifty_missions_at_a_time_none_lost_none_unchecked_memory_flat(tmp_path):
    out = tmp_path / "soak.json"
    r = subprocess.run([sys.executable, str(ROOT / "bench" / "soak.py"), "--minutes", "0.5",
                        "--concurrent", "50", "--json", str(out)], capture_output=True, text=True,
                       timeout=900, cwd=ROOT)
    assert r.returncode == 0, r.stdout + r.stderr
    result = json.loads(out.read_text())
    assert result["missions"] >= 100 and result["lost"] == 0, result
    assert result["outcomes"] == {"completed/safe": result["ended"]}, result  # none unchecked
    oracle = result["in_process"]
    assert oracle["status"] == "completed" and oracle["verdict"] == "safe" and oracle["states_checked"] > 1000
    verdicts = result["verdicts"]
    assert verdicts["equal_to_in_process"] == result["ended"] and verdicts["differ"] == {}, verdicts
    assert result["restarted"] == [], result
    for service, m in result["memory"].items():
        # Flat: what grows after the warm-up is bounded (histories and caches are capped); a few
        # megabytes over a few hundred missions, where 100 kB kept per mission would show.
        assert m["growth_kib"] < 32 * 1024, (service, m)
