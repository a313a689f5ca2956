"""What every service process shares (services.bus.runner): its nice value, and its freed
heap goes back to the system, so a resident size measured at rest (the soak's) is what the
process holds."""

from __future__ import annotations

import subprocess
import sys

import pytest

from tests.support.paths import ROOT

pytestmark = pytest.mark.system  # a process of its own: its heap is what is measured

# A burst of small objects (as a recorder's backlog is), freed; the resident size before the
# trim, and after it.
BURST = """
import sys
from services.bus.runner import release_memory

def rss():
    for line in open("/proc/self/status"):
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) // 1024

burst = [bytes(3000) for _ in range(100_000)]
survivors = burst[::100]  # a few live blocks spread over it: glibc keeps the pages between
del burst
kept = rss()
release_memory()
print(kept, rss())
"""


def test_the_freed_heap_goes_back_to_the_system():
    r = subprocess.run([sys.executable, "-c", BURST], capture_output=True, text=True, cwd=ROOT,
                       timeout=60)
    assert r.returncode == 0, r.stderr
    before, after = map(int, r.stdout.split())
    # About 300 MB freed in 3 kB pieces: the trim hands back most of it.
    assert before - after > 100, (before, after)


def test_a_services_niceness_is_its_own_unless_the_environment_says_otherwise(monkeypatch, capsys):
    from services.bus.runner import _niceness

    monkeypatch.delenv("FLYALONG_NICE_RECORDER", raising=False)
    assert _niceness("recorder", 10) == 10
    monkeypatch.setenv("FLYALONG_NICE_RECORDER", "0")
    assert _niceness("recorder", 10) == 0
    monkeypatch.setenv("FLYALONG_NICE_RECORDER", "low")
    assert _niceness("recorder", 10) == 10
    assert "FLYALONG_NICE_RECORDER: expected a whole number, got 'low'" in capsys.readouterr().err


def test_every_log_line_has_one_layout(capsys):
    """A service's own lines and a `logging` logger's (the API's) come out alike, on stderr."""
    import logging

    from services.bus.runner import log

    log("recorder", "recording into /tmp/x")
    logging.getLogger("flyalong.api").warning("GET /missions: the database is unavailable")
    logging.getLogger("flyalong.api").debug("not shown: INFO and above")
    assert capsys.readouterr().err.splitlines() == [
        "[recorder] recording into /tmp/x", "[api] GET /missions: the database is unavailable"]


def test_a_log_line_to_a_closed_stderr_is_dropped_quietly(monkeypatch):
    import io

    from services.bus.runner import log

    gone = io.StringIO()
    gone.close()
    monkeypatch.setattr("sys.stderr", gone)
    log("viewer", "nobody reads this")  # no exception, nothing printed about it
