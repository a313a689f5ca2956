"""`flyalong simulate` as a user runs it: a real subprocess, files on disk, exit codes."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from tests.support.paths import PAPER, ROOT

pytestmark = pytest.mark.system  # every test runs `flyalong` as a subprocess

FLYALONG = [sys.executable, "-m", "services.cli"]


def run(*args: str, cwd: Path = ROOT) -> subprocess.CompletedProcess:
    return subprocess.run([*FLYALONG, *args], cwd=cwd, capture_output=True, text=True,
                          timeout=300, env={**os.environ, "PYTHONPATH": str(ROOT)})


def short_mission(tmp_path: Path, **top) -> Path:
    data = yaml.safe_load(PAPER.read_text())
    data["id"] = "cli-short"
    data["trajectory"][0]["duration"] = 8.0
    data["trajectory"][1]["duration"] = 16.0
    data["trajectory"][2]["duration"] = 0.5
    data["control"]["rate_hz"] = 500
    data["state_rate_hz"] = 20
    data.update(top)
    p = tmp_path / "m.yaml"
    p.write_text(yaml.safe_dump(data))
    return p


def on_a_terminal(*args: str) -> bytes:
    """What `flyalong` writes to stderr when that is a terminal (a pty of 120 columns)."""
    import fcntl
    import pty
    import struct
    import termios

    main, sub = pty.openpty()
    fcntl.ioctl(sub, termios.TIOCSWINSZ, struct.pack("HHHH", 40, 120, 0, 0))
    p = subprocess.Popen([*FLYALONG, *args], cwd=ROOT, stdout=subprocess.DEVNULL, stderr=sub,
                         env={**os.environ, "PYTHONPATH": str(ROOT)})
    os.close(sub)
    out = b""
    while True:
        try:
            chunk = os.read(main, 65536)
        except OSError:  # the other end closed: the process has ended
            break
        if not chunk:
            break
        out += chunk
    os.close(main)
    assert p.wait(timeout=300) == 0
    return out


def test_the_progress_bar_is_for_a_terminal_only(tmp_path: Path):
    mission = str(short_mission(tmp_path))
    shown = on_a_terminal("simulate", mission, "--out", str(tmp_path / "a"), "--no-plots")
    assert b"cli-short: 100%|" in shown and b"24.5/24.5 s sim" in shown
    # Into a file or a pipe (a CI log): no bar, whose every redraw would land in the log.
    r = run("simulate", mission, "--out", str(tmp_path / "b"), "--no-plots")
    assert r.returncode == 0 and "s sim" not in r.stderr and "%|" not in r.stderr, r.stderr


def test_simulate_writes_results(tmp_path: Path):
    out = tmp_path / "out"
    r = run("simulate", str(short_mission(tmp_path)), "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert "completed: 24.50 s simulated" in r.stdout
    assert "base turned" in r.stdout and f"results in {out}/" in r.stdout
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "completed"
    with open(out / "states.csv", newline="") as f:
        rows = list(csv.reader(f))
    assert len(rows) - 1 == summary["states"] == 24.5 * 20 + 1
    assert rows[0][0] == "t" and rows[-1][0] == "24.5"
    for name in ("joints.png", "base_drift.png", "tracking.png", "path.png", "plan.json"):
        assert (out / name).stat().st_size > 1000, name
    # A second run appends to the text log (the paper's storage), summary is replaced.
    r = run("simulate", str(short_mission(tmp_path)), "--out", str(out), "--no-plots", "--quiet")
    assert r.returncode == 0
    with open(out / "states.csv", newline="") as f:
        assert len(list(csv.reader(f))) == 2 * summary["states"] + 1


def test_bad_mission_names_the_field(tmp_path: Path):
    bad = short_mission(tmp_path)
    data = yaml.safe_load(bad.read_text())
    data["trajectory"][1]["radius"] = -1
    bad.write_text(yaml.safe_dump(data))
    r = run("simulate", str(bad), "--out", str(tmp_path / "o"))
    assert r.returncode == 2
    assert r.stderr.strip() == (f"flyalong: error: {bad}: trajectory[1].circle.radius: "
                                "Input should be greater than 0")
    assert "Traceback" not in r.stderr


def _listed(stdout: str, out: Path) -> list[str]:
    line = next(x for x in stdout.splitlines() if x.startswith(f"results in {out}/ ("))
    return line.split("(", 1)[1].rstrip(")").split(", ")


def test_a_bad_field_found_while_planning_exits_2_and_is_recorded(tmp_path: Path):
    for bad in ({"robot": "hubble"}, {"initial": {"joints_deg": [0.0, 0.0, 0.0]}}):
        out = tmp_path / "o"
        r = run("simulate", str(short_mission(tmp_path, **bad)), "--out", str(out), "--quiet")
        assert r.returncode == 2, (bad, r.stderr)
        assert "FAILED (invalid)" in r.stdout and "tracking error" not in r.stdout
        assert "collision verdict: UNCHECKED" in r.stdout
        assert r.stderr.startswith("flyalong: error: ") and "Traceback" not in r.stderr
        summary = json.loads((out / "summary.json").read_text())
        assert (summary["status"], summary["verdict"], summary["failure"]["reason"]) == \
            ("failed", "unchecked", "invalid")
        listed = _listed(r.stdout, out)  # only what was written, and all of it is there
        assert listed == ["cli-short.mcap", "summary.json"]
        assert all((out / name).is_file() for name in listed)
    assert "initial.joints_deg: robot 'chaser' has 6 joints" in r.stdout


def test_an_impossible_mission_exits_1_and_is_recorded(tmp_path: Path):
    data = yaml.safe_load(short_mission(tmp_path).read_text())
    data["trajectory"][1]["radius"] = 3.0
    p = tmp_path / "far.yaml"
    p.write_text(yaml.safe_dump(data))
    out = tmp_path / "o"
    r = run("simulate", str(p), "--out", str(out), "--quiet")
    assert r.returncode == 1, r.stderr
    assert "FAILED (unreachable)" in r.stdout and "beyond its reach" in r.stdout
    assert json.loads((out / "summary.json").read_text())["failure"]["reason"] == "unreachable"


def test_exit_codes_of_the_collision_presets(tmp_path: Path):
    """The presets end as their names say, with the exit codes of the README's table."""
    for preset, code, status_line, verdict in [
        ("hit-carrier", 1, "FAILED (collision) at t=8.401 s: end_detector touches carrier/bus",
         "COLLISION"),
    ]:
        out = tmp_path / preset
        r = run("simulate", str(ROOT / "models" / "missions" / f"{preset}.yaml"), "--out", str(out),
                "--quiet", "--no-plots")
        assert r.returncode == code, r.stderr
        assert status_line in r.stdout and f"collision verdict: {verdict}" in r.stdout


def test_console_script_is_installed():
    exe = Path(sys.executable).parent / "flyalong"
    r = subprocess.run([str(exe), "--help"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and "simulate" in r.stdout


def test_up_refuses_an_unknown_service():
    r = run("up", "--only", "planner,telescope")
    assert r.returncode == 2
    assert r.stderr.strip().startswith("flyalong: error: --only: unknown service 'telescope'")
