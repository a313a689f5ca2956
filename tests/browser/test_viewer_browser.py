"""The viewer in a real browser: Debian's chromium, headless, WebGL in software (SwiftShader),
driven by Playwright. A live paper mission through `flyalong up`: the robot is drawn and
moves; bad streams show in the GUI; a recording plays back with the same controls.

Screenshots are kept in the test's tmp folder (the path is printed) to look at."""

from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from services.client import wait_for_services
from services.messages import encode, load_mission
from tests.support.browser import (  # noqa: F401 - browser: a fixture
    browser,
    changed,
    dismiss_webgl_notice,
    grab,
    on_page,
    open_viewer,
    set_checkbox,
)
from tests.support.missions import short_paper
from tests.support.paths import PAPER
from tests.support.system import ROOT, Running, System, free_port
from tests.support.viewer import mission_messages, write_mcap

pytestmark = pytest.mark.system  # and the ones that drive chromium: browser

T_TEXT = re.compile(r"t = (\d+\.\d+) s")
OVERLAYS = ("Planned path", "Probe trace", "Base drift", "Closest pair")


def shown_time(page) -> float:
    """The mission time the GUI says is on screen."""
    text = page.get_by_text(T_TEXT).first.inner_text()
    match = T_TEXT.search(text)
    assert match, text
    return float(match.group(1))


def spec_duration(spec) -> float:
    return sum(seg.duration or 0.0 for seg in spec.trajectory)


@pytest.fixture(scope="module")
def system(tmp_path_factory):
    s = System(prefix="viewertest")
    s.env["FLYALONG_RECORDINGS"] = str(tmp_path_factory.mktemp("recorded"))  # not the repo's
    s.start()
    yield s
    s.stop()


@pytest.mark.browser
def test_live_mission_robot_drawn_and_moving(browser, system, tmp_path):  # noqa: F811
    out = system.read_output()
    assert f"viewer: http://127.0.0.1:{system.viewer_port}" in out
    spec = load_mission(PAPER)
    mission = tmp_path / "paper.yaml"
    shutil.copy(PAPER, mission)
    result: dict = {}
    submit = threading.Thread(target=lambda: result.update(
        r=system.run("submit", str(mission), "--rtf", "3", timeout=120)))
    # The paper mission at 3x (28 s) and half the pixels: a software-rendered page on a busy
    # machine answers slowly, and both pictures must be taken before the mission ends.
    page = open_viewer(browser, f"http://127.0.0.1:{system.viewer_port}", scale=0.5)
    dismiss_webgl_notice(page)
    # Only the robot and the target: the lines change too and would blur the check. (Set
    # before the mission starts: the GUI of a software-rendered page is slow to click.)
    for label in OVERLAYS:
        set_checkbox(page, label, False)
    submit.start()
    try:
        # The GUI lists the mission and follows it live.
        on_page(lambda: page.get_by_role("cell", name=spec.id, exact=True).count(), 30, "mission listed")
        on_page(lambda: shown_time(page) > 2.0, 30, "states on screen")
        assert page.get_by_text("● live").count() == 1
        first = grab(page, tmp_path / "live-1.png", settle=0.3)
        t1 = shown_time(page)
        on_page(lambda: shown_time(page) > t1 + 8.0, 30, "the mission to go on")
        second = grab(page, tmp_path / "live-2.png", settle=0.3)
        t2 = shown_time(page)
        # Two moments of the mission as it was streamed live (on a loaded machine the second
        # picture can come as late as the mission's last state).
        assert t1 < t2 <= spec_duration(spec), f"not two moments of the live mission: {t1} s, {t2} s"
        set_checkbox(page, "Robot", False)
        no_robot = grab(page, tmp_path / "live-no-robot.png")
        # Where the robot is drawn: what disappears with it (the target stays, space is black).
        robot_1, robot_2 = changed(first, no_robot), changed(second, no_robot)
        print(f"\nscreenshots in {tmp_path}: robot {robot_1.sum()} / {robot_2.sum()} px, "
              f"shown up to t={t1:.1f} / {t2:.1f} s")
        assert robot_1.sum() > 3000 and robot_2.sum() > 3000, "the robot is not drawn"
        ys, xs = np.nonzero(robot_1 | robot_2)
        region = (slice(ys.min(), ys.max() + 1), slice(xs.min(), xs.max() + 1))
        moved = changed(first, second)[region]
        print(f"robot region {xs.min()}-{xs.max()} x {ys.min()}-{ys.max()}: {moved.sum()} px changed")
        assert moved.sum() > 800, "the robot did not move between the screenshots"
        overlap = (robot_1 & robot_2).sum() / (robot_1 | robot_2).sum()
        assert overlap < 0.95, f"the robot's silhouette barely changed ({overlap:.3f})"
        # Everything back on (this page's own layers: the next page starts with its own).
        set_checkbox(page, "Robot", True)
        for label in OVERLAYS:
            set_checkbox(page, label, True)
    finally:
        submit.join(timeout=120)
        page.close()
    r = result["r"]
    if r.returncode != 0:  # the viewer's part is done; the mission's outcome is the system's
        print(f"(submit ended with {r.returncode}: {r.stderr.strip()})")
    # The mission over, at full resolution: the closed circle, the probe back, the base not.
    page = open_viewer(browser, f"http://127.0.0.1:{system.viewer_port}")
    dismiss_webgl_notice(page)
    on_page(lambda: page.get_by_text("received 85.00 of 85.0 s").count(), 15, "the whole mission")
    end = grab(page, tmp_path / "live-end.png", settle=3.0)
    assert changed(end, no_robot).sum() > 3000  # robot and lines drawn again
    page.close()


@pytest.mark.browser
def test_bad_streams_show_in_the_gui_and_the_viewer_survives(browser, system, paper_spec):  # noqa: F811
    page = open_viewer(browser, f"http://127.0.0.1:{system.viewer_port}")
    short = short_paper(paper_spec)
    states = [m for t, m in mission_messages(short) if t == "state"][:50]
    with system.bus() as bus:
        # Once this session sees the viewer's token it knows the viewer's subscription (declared
        # before the token): nothing published from here on is lost to a route not yet made.
        wait_for_services(bus, ("viewer",), timeout=15)
        for i in range(5):
            garbage = b'{"mission_id": "bad-stream", "t": "soon"' + bytes([i])
            bus.put(bus.keys.mission("bad-stream", "state"), garbage)
        alien = short.model_copy(update={"id": "alien-robot", "robot": "no-such-robot"})
        bus.put(bus.keys.mission("alien-robot", "spec"), alien)
        for s in states[:10]:
            bus.put(bus.keys.mission("alien-robot", "state"), s.model_copy(update={"mission_id": alien.id}))
        problems = page.get_by_text("Stream problems")
        on_page(lambda: problems.count(), 15, "the problems to show")
        panel = page.locator("h3", has_text="Stream problems").locator("xpath=..")
        text = on_page(lambda: (lambda t: t if "alien-robot" in t and "bad-stream" in t else None)(
            panel.inner_text()), 15, "both bad missions named")
        assert "not valid JSON" in text
        assert "unknown robot 'no-such-robot'" in text
        # Still alive and drawing: a good mission after the bad ones is listed and shown.
        good = short.model_copy(update={"id": "after-bad"})
        bus.put(bus.keys.mission("after-bad", "spec"), good)
        for s in states:
            bus.put(bus.keys.mission(good.id, "state"), encode(s.model_copy(update={"mission_id": good.id})))
        on_page(lambda: page.get_by_role("cell", name=good.id, exact=True).count(), 15, "after-bad listed")
    assert system.proc is not None and system.proc.poll() is None
    assert "exited with code" not in system.read_output()  # the supervisor restarted nothing
    page.close()


@pytest.fixture(scope="module")
def recording(tmp_path_factory, paper_spec) -> Path:
    short = short_paper(paper_spec)
    folder = tmp_path_factory.mktemp("recordings")
    return write_mcap(folder / "paper-short.mcap", short.id, mission_messages(short))


@pytest.mark.browser
def test_flyalong_view_plays_a_recording_with_the_same_controls(browser, recording, tmp_path):  # noqa: F811
    port = free_port()
    env = {**os.environ, "PYTHONPATH": str(ROOT), "FLYALONG_RECORDINGS": str(recording.parent)}
    cmd = [sys.executable, "-m", "services.cli", "view", str(recording), "--port", str(port)]
    view = Running(cmd, env, stop_signal=signal.SIGTERM)
    try:
        line = view.out.wait_for(lambda line: line.startswith("viewer:"), 30, "the viewer's URL")
        assert f"http://127.0.0.1:{port}" in line and "paper-short (paper-short.mcap)" in line
        page = open_viewer(browser, f"http://127.0.0.1:{port}")
        dismiss_webgl_notice(page)
        name = "paper-short (paper-short.mcap)"
        on_page(lambda: page.get_by_role("cell", name=name).count(), 15, "the recording listed")
        on_page(lambda: page.get_by_text("▶ playing").count(), 10, "playing from the start")
        page.get_by_role("button", name="Pause", exact=True).click()
        on_page(lambda: page.get_by_text("paused ·").count(), 10, "paused")
        held = shown_time(page)
        time.sleep(1.5)
        assert shown_time(page) == held  # paused holds
        # Scrub: type a time into the slider's box.
        row = page.locator("label", has_text="Time (s)").locator(
            "xpath=ancestor::div[contains(@class, 'mantine-Flex-root')][1]")
        box = row.locator("input").last
        box.fill("12")
        box.press("Enter")
        on_page(lambda: abs(shown_time(page) - 12.0) < 0.02, 10, "the scrubbed time")
        at_12 = grab(page, tmp_path / "view-12s.png")
        box.fill("20")
        box.press("Enter")
        on_page(lambda: abs(shown_time(page) - 20.0) < 0.02, 10, "the scrubbed time")
        at_20 = grab(page, tmp_path / "view-20s.png")
        assert changed(at_12, at_20).sum() > 500  # another moment, another picture
        # Speed, then play: time runs at 5x.
        page.get_by_label("Speed", exact=True).click()
        page.get_by_role("option", name="5×", exact=True).click()
        box.fill("2")
        box.press("Enter")
        on_page(lambda: abs(shown_time(page) - 2.0) < 0.02, 10, "back to 2 s")
        page.get_by_role("button", name="Play", exact=True).click()
        start = time.monotonic()
        on_page(lambda: shown_time(page) > 8.0, 10, "playing at 5x")
        rate = (shown_time(page) - 2.0) / (time.monotonic() - start)
        assert 2.5 < rate < 7.5, rate
        # Open another recording from the GUI: upload a copy under another name.
        copy = tmp_path / "uploaded-copy.mcap"
        shutil.copy(recording, copy)
        page.locator("input[type=file]").set_input_files(str(copy))
        on_page(lambda: page.get_by_role("cell", name="paper-short (uploaded-copy.mcap)").count(), 20,
                 "the uploaded recording listed")
        on_page(lambda: page.get_by_text("paper-short (uploaded-copy.mcap) — ").count(), 10, "it shown")
        # Choose the first one again from the list.
        page.get_by_label("Mission", exact=True).click()
        page.get_by_role("option", name=name, exact=True).click()
        on_page(lambda: page.get_by_text(f"{name} — ").count(), 10, "the chosen mission shown")
        page.close()
    finally:
        out = view.stop(timeout=15)
    assert view.proc.returncode == 0, out


def test_view_refuses_a_bad_file_and_a_busy_port(tmp_path, recording):
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"nothing like mcap" * 20)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    r = subprocess.run([sys.executable, "-m", "services.cli", "view", str(bad)], env=env, cwd=ROOT,
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "not a readable MCAP recording" in r.stderr
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        cmd = [sys.executable, "-m", "services.cli", "view", str(recording), "--port", str(port)]
        r = subprocess.run(cmd, env=env, cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert r.returncode == 1 and f"port {port} is in use" in r.stderr

