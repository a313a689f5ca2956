"""A short soak (bench/soak.py, run as a user runs it): 20 missions in flight for a minute
through the whole system (plus draining), none lost, no service restarted, memory flat."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from .conftest import ROOT

pytestmark = [pytest.mark.soak, pytest.mark.system]


def test_twenty_missions_at_a_time_none_lost_memory_flat(tmp_path):
    out = tmp_path / "soak.json"
    r = subprocess.run([sys.executable, str(ROOT / "bench" / "soak.py"), "--minutes", "1",
                        "--concurrent", "20", "--json", str(out)], capture_output=True, text=True,
                       timeout=900, cwd=ROOT)
    assert r.returncode == 0, r.stdout + r.stderr
    result = json.loads(out.read_text())
    assert result["missions"] >= 20 and result["lost"] == 0, result
    assert result["outcomes"] == {"completed/safe": result["ended"]}, result
    assert result["restarted"] == [], result
    for service, m in result["memory"].items():
        # Flat: what grows after the warm-up is bounded (histories and caches are capped).
        assert m["growth_kib"] < 64 * 1024, (service, m)
