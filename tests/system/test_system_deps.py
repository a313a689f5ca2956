"""scripts/system-deps, which `make test` runs first: it installs a missing system package with
apt-get as root, and otherwise names it and fails. Run for real, with fake `id` and `apt-get`
first on PATH (nothing is installed) and a missing path in a scratch folder."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest

pytestmark = pytest.mark.system  # runs the script and make

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "scripts" / "system-deps"


def run(tmp_path: Path, uid: int, *wants: str, creates: Path | None = None):
    """Run the script as user `uid`; return it and the apt-get calls it made."""
    bin_ = tmp_path / "bin"
    bin_.mkdir(exist_ok=True)
    (bin_ / "id").write_text(f"#!/bin/sh\necho {uid}\n")
    # Records each call with DEBIAN_FRONTEND; `install` makes the file the package would.
    (bin_ / "apt-get").write_text(
        '#!/bin/sh\necho "$DEBIAN_FRONTEND $*" >> "$APT_LOG"\n'
        'if [ "$1" = install ] && [ -n "$CREATES" ]; then touch "$CREATES"; fi\n')
    for tool in ("id", "apt-get"):
        (bin_ / tool).chmod(0o755)
    log = tmp_path / "apt.log"
    env = {**os.environ, "PATH": f"{bin_}:/usr/bin:/bin", "APT_LOG": str(log),
           "CREATES": str(creates or "")}
    env.pop("DEBIAN_FRONTEND", None)
    r = subprocess.run([str(SCRIPT), *wants], env=env, capture_output=True, text=True, timeout=30)
    return r, log.read_text().splitlines() if log.exists() else []


def test_as_root_a_missing_package_is_installed_non_interactively(tmp_path):
    chromium = tmp_path / "usr-bin-chromium"
    r, apt = run(tmp_path, 0, f"{chromium}=chromium", creates=chromium)
    assert r.returncode == 0, r.stderr
    assert apt == ["noninteractive update", "noninteractive install -y chromium"]


def test_as_a_user_it_names_the_package_and_fails(tmp_path):
    r, apt = run(tmp_path, 1000, f"{tmp_path / 'missing'}=chromium")
    assert r.returncode == 1 and apt == []
    assert r.stderr.splitlines() == [
        "system-deps: missing system packages; install them with: sudo apt-get install -y chromium"]


def test_nothing_is_done_when_the_path_is_there(tmp_path):
    present = tmp_path / "chromium"
    present.touch()
    for uid in (0, 1000):
        r, apt = run(tmp_path, uid, f"{present}=chromium")
        assert r.returncode == 0 and apt == [] and r.stdout == r.stderr == ""


def test_an_install_that_does_not_bring_the_path_fails(tmp_path):
    r, apt = run(tmp_path, 0, f"{tmp_path / 'missing'}=chromium")
    assert r.returncode == 1 and len(apt) == 2
    assert "chromium is installed but" in r.stderr


def test_make_test_runs_it_for_chromium_and_ci_relies_on_make_test():
    dry = subprocess.run(["make", "--no-print-directory", "-n", "test"], cwd=ROOT,
                         capture_output=True, text=True, check=True)
    first = dry.stdout.splitlines()[0].split()
    assert first[0] == "scripts/system-deps" and "/usr/bin/chromium=chromium" in first[1:]
    ci = (ROOT / ".ci" / "run").read_text()
    assert "apt-get" not in ci and ci.rstrip().endswith("make test")
