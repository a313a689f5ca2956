"""The viewer as a new user met it, in a real browser (Debian's chromium, headless, software
WebGL, driven by Playwright) at 1280x800: the scene drawn as soon as the page opens, the plots
in view and no panel over the target, the Recordings list finding new files by itself, Live on
a mission that is over, clearance in mm, one verdict in the status and the list, and a replay
into a live system drawn with its target, its planned path and its own pace.

Screenshots are kept in each test's tmp folder (the path is printed) to look at."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from services.client import wait_for_services
from tests.support.browser import (  # noqa: F401 - browser: a fixture
    VIEWPORT,
    browser,
    changed,
    dismiss_webgl_notice,
    grab,
    open_viewer,
    set_checkbox,
)
from tests.support.missions import record_mission, short_paper
from tests.support.system import ROOT, System, free_port, stop_process
from tests.support.viewer import mission_messages, write_mcap

pytestmark = [pytest.mark.system, pytest.mark.browser]  # viewer processes, `flyalong up`, chromium
NAME = "paper-short (paper-short.mcap)"


def until(check, timeout: float, what: str, poll: float = 0.25):
    """The first true value of check() within timeout s (a software-rendered page answers slowly:
    asked 4 times a second)."""
    deadline = time.monotonic() + timeout
    while True:
        try:
            got = check()
        except Exception:  # the page is busy or the element not there yet
            got = None
        if got:
            return got
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout:g} s waiting for {what}")
        time.sleep(poll)


def show_tab(page, name: str) -> None:
    """Click a plots tab until it is the one shown (a busy software-rendered page can drop a
    click, and Playwright's own checks time out on it)."""
    tab = page.get_by_role("tab", name=name)
    for _ in range(4):
        if tab.get_attribute("aria-selected") == "true":
            return
        try:
            tab.click(force=True, timeout=30_000)
            until(lambda: tab.get_attribute("aria-selected") == "true", 8, f"the {name} tab")
            return
        except Exception:  # the click timed out on a busy page, or was dropped
            continue
    raise AssertionError(f"could not show the {name} tab")


def status_text(page) -> str:
    """The status panel's text (its first line names the mission shown)."""
    return page.locator("p", has_text=" — ").first.inner_text()


# ---- one `flyalong view` of a recording, run where a new user would start it


@pytest.fixture(scope="module")
def viewer(tmp_path_factory, paper_spec):
    """`flyalong view` of a short recording; its Recordings folder starts empty (and it runs in a
    folder without runs/, so that nothing else is listed)."""
    short = short_paper(paper_spec)
    files = tmp_path_factory.mktemp("files")
    recording = write_mcap(files / "paper-short.mcap", short.id, mission_messages(short))
    watched = tmp_path_factory.mktemp("watched")
    port = free_port()
    env = {**os.environ, "PYTHONPATH": str(ROOT), "FLYALONG_RECORDINGS": str(watched)}
    cmd = [sys.executable, "-m", "services.cli", "view", str(recording), "--port", str(port)]
    proc = subprocess.Popen(cmd, env=env, cwd=tmp_path_factory.mktemp("cwd"), stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    try:
        line = ""
        while not line.startswith("viewer:"):
            line = proc.stdout.readline()
            assert line, "flyalong view ended before printing its URL"
        yield {"url": f"http://127.0.0.1:{port}", "recording": recording, "watched": watched}
    finally:
        stop_process(proc)


@pytest.fixture(scope="module")
def page(browser, viewer):  # noqa: F811
    page = open_viewer(browser, viewer["url"])
    dismiss_webgl_notice(page)
    until(lambda: page.get_by_role("cell", name=NAME).count(), 30, "the recording listed")
    # Held still: a page that draws no motion answers clicks sooner (software WebGL).
    page.get_by_role("button", name="Pause", exact=True).click(force=True)
    yield page
    page.close()


def test_the_scene_is_drawn_as_soon_as_the_page_opens(browser, viewer, tmp_path):  # noqa: F811
    """viser holds its WebGL canvas at 5 % opacity until the environment map is decoded: 5-15 s
    without a GPU. The canvas must be fully drawn once the GUI is there."""
    page = browser.new_page(viewport=VIEWPORT)
    try:
        page.goto(viewer["url"])
        page.get_by_text("Mission", exact=True).first.wait_for(timeout=60_000)
        opacity = "() => [...document.querySelectorAll('canvas')].map(c => getComputedStyle(c).opacity)"
        seen = until(lambda: page.evaluate(opacity), 5, "the canvases")
        page.screenshot(path=str(tmp_path / "opened.png"))
        print(f"\nscreenshot in {tmp_path}; canvas opacities {seen}")
        assert seen and all(float(o) == 1.0 for o in seen), f"the scene is dimmed: opacity {seen}"
    finally:
        page.close()


def test_at_1280x800_the_plots_are_in_view_and_no_panel_covers_the_target(page, tmp_path):
    # The plots: each chart (on its tab, if it has one) wholly inside the window.
    for tab, title in (("Joints", "Joint angles (deg)"), ("Base drift", "Base attitude drift (deg)"),
                       ("Clearance", "Clearance (mm)")):
        if page.get_by_role("tab", name=tab).count():
            show_tab(page, tab)
        chart = page.locator(".uplot", has_text=title)
        until(lambda chart=chart: chart.is_visible(), 15, f"the {tab} chart")
        box = chart.bounding_box()
        assert box["y"] >= 0 and box["y"] + box["height"] <= VIEWPORT["height"], (tab, box)
        assert box["x"] >= 0 and box["x"] + box["width"] <= VIEWPORT["width"], (tab, box)
    if page.get_by_role("tab", name="Joints").count():
        show_tab(page, "Joints")
    # The target: where it is drawn (what disappears with it), and nothing over it or at its edge.
    page.get_by_role("button", name="Pause", exact=True).click(force=True)
    with_target = grab(page, tmp_path / "with-target.png", settle=2.0)
    set_checkbox(page, "Target", False)
    without = grab(page, tmp_path / "without-target.png", settle=2.0)
    set_checkbox(page, "Target", True)
    # Where the target is drawn: what changes on the canvas (the panel beside it scrolls).
    canvas = page.evaluate("""() => { const r = [...document.querySelectorAll('canvas')].sort(
        (a, b) => b.width * b.height - a.width * a.height)[0].getBoundingClientRect();
        return [r.right, r.bottom]; }""")
    full = np.abs(with_target - without).sum(axis=2) > 40
    full[:, int(canvas[0]):] = False
    full[int(canvas[1]):, :] = False
    ys, xs = np.nonzero(full)
    print(f"\nscreenshots in {tmp_path}: target {full.sum()} px in x {xs.min()}-{xs.max()}, "
          f"y {ys.min()}-{ys.max()}")
    assert full.sum() > 5000, "the target is not drawn"
    x0, x1 = (int(v) for v in np.percentile(xs, [0.5, 99.5]))
    y0, y1 = (int(v) for v in np.percentile(ys, [0.5, 99.5]))
    # Each point of the target's box, and a ring 10 px around it, must show the canvas itself
    # (no panel over it) and lie inside it (the target not cut). The overlays' labels are HTML
    # over the canvas too: off for this look.
    set_checkbox(page, "Closest pair", False)
    set_checkbox(page, "Base drift", False)
    points = [(x, y) for x in range(x0, x1 + 1, 25) for y in range(y0, y1 + 1, 25)]
    points += [(x, y) for x in range(x0 - 10, x1 + 11, 25) for y in (y0 - 10, y1 + 10)]
    points += [(x, y) for y in range(y0 - 10, y1 + 11, 25) for x in (x0 - 10, x1 + 10)]
    covered = page.evaluate("""(points) => {
        const canvas = [...document.querySelectorAll('canvas')].sort(
            (a, b) => b.width * b.height - a.width * a.height)[0];
        const r = canvas.getBoundingClientRect();
        const same = (q) => q.left === r.left && q.top === r.top && q.width === r.width
            && q.height === r.height;
        return points.filter(([x, y]) => {
            const el = document.elementFromPoint(x, y);
            const inside = x >= r.left && x < r.right && y >= r.top && y < r.bottom;
            // the canvas, or a wrapper of exactly its box (pointer events go to those)
            const view = el !== null && (el === canvas || (el.contains(canvas)
                && same(el.getBoundingClientRect())));
            return !(inside && view);
        });
    }""", points)
    set_checkbox(page, "Closest pair", True)
    set_checkbox(page, "Base drift", True)
    assert not covered, f"the target is covered or cut at {covered[:8]} ({len(covered)} of {len(points)})"


def test_the_recordings_list_finds_new_files_by_itself(page, viewer):
    page.get_by_text("Recordings", exact=True).first.click(force=True)  # open the folder
    box = page.get_by_label("File", exact=True)
    until(lambda: box.is_visible(), 10, "the File list")
    assert box.input_value() == "(none found)"
    arrived = viewer["watched"] / "arrived-later.mcap"
    shutil.copy(viewer["recording"], arrived)  # as the recorder writes one while the page is open
    until(lambda: box.input_value() == str(arrived), 15, "the new recording listed (no Refresh)")
    page.get_by_text("Recordings", exact=True).first.click(force=True)  # closed again


def test_live_on_a_mission_that_is_over_shows_its_end(page):
    page.get_by_role("button", name="Pause", exact=True).click(force=True)
    until(lambda: "paused ·" in status_text(page), 10, "paused")
    page.get_by_role("button", name="Live", exact=True).click(force=True)
    until(lambda: "● end of recording" in status_text(page), 10, "Live: the end of the recording")
    time.sleep(1.0)
    text = status_text(page)
    assert "paused" not in text and "t = 24.50 s" in text, text


def test_clearance_in_mm_and_one_verdict_in_the_status_and_the_list(page):
    text = until(lambda: (lambda t: t if "closest" in t else None)(status_text(page)), 10, "the closest pair")
    assert re.search(r"closest \S+ / \S+: \d+\.\d mm", text) and " cm" not in text, text
    assert "completed, verdict ✔ safe" in text, text
    row = page.get_by_role("row", name=re.compile(re.escape(NAME)))
    assert "✔ safe" in row.inner_text() and "completed" in row.inner_text()
    show_tab(page, "Clearance")
    assert page.locator(".uplot", has_text="Clearance (mm)").count() == 1
    show_tab(page, "Joints")


# ---- a replay into a live system


@pytest.fixture(scope="module")
def system(tmp_path_factory):
    s = System(prefix="viewerux")
    s.env["FLYALONG_RECORDINGS"] = str(tmp_path_factory.mktemp("recorded"))
    s.start()
    yield s
    s.stop()


@pytest.fixture(scope="module")
def flown(tmp_path_factory, paper_spec) -> Path:
    """A recording as `flyalong simulate` writes it (log times on the mission's timeline): the
    short paper mission with a 40 s circle, 12 s at 4x."""
    spec = short_paper(paper_spec)
    data = spec.model_dump(exclude_none=True)
    data["id"], data["trajectory"][1]["duration"] = "flown", 40.0
    spec = type(spec).model_validate(data)
    return record_mission(spec, tmp_path_factory.mktemp("flown") / "flown.mcap")


def test_a_replay_into_a_live_system_shows_its_target_path_and_pace(browser, system, flown, tmp_path):  # noqa: F811
    page = open_viewer(browser, f"http://127.0.0.1:{system.viewer_port}", scale=0.5)
    dismiss_webgl_notice(page)
    with system.bus() as bus:
        wait_for_services(bus, ("viewer", "planner", "kinematics"), timeout=15)
    proc = subprocess.Popen(system.cli("replay", str(flown), "--speed", "4", "--id", "replayed"),
                            env=system.env, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    try:
        # While it streams: a replay, the plan's duration known, at the replay's pace.
        text = until(lambda: (lambda t: t if "replayed at" in t else None)(status_text(page)), 20,
                     "the replay's pace")
        print(f"\nstatus during the replay: {text!r}")
        assert "replayed (replay) — " in text and "of 48.5 s)" in text, text
        pace = float(re.search(r"states replayed at ([\d.]+)× real time", text).group(1))
        assert 3.0 < pace < 5.0, text  # 4x (the recording's own "real-time factor 1" is not it)
        assert "as recorded: " in text
    finally:
        out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    assert "not replaying spec on the mission's key" in err  # a planner is live: nothing flew again
    until(lambda: "completed" in status_text(page), 15, "the replay's end")
    assert page.get_by_text("no spec received").count() == 0
    row = page.get_by_role("row", name=re.compile(r"^replayed "))
    assert re.match(r"replayed\s+replay\s+completed\s+✔ safe", row.inner_text()), row.inner_text()
    # Its target and planned path are drawn: what disappears without them.
    page.get_by_role("button", name="Pause", exact=True).click(force=True)
    before = grab(page, tmp_path / "replay-with-target.png", settle=2.0)
    set_checkbox(page, "Target", False)
    set_checkbox(page, "Planned path", False)
    after = grab(page, tmp_path / "replay-without-target.png", settle=2.0)
    set_checkbox(page, "Target", True)
    set_checkbox(page, "Planned path", True)
    gone = changed(before, after).sum()
    print(f"screenshots in {tmp_path}: {gone} px go with the target and the path")
    assert gone > 3000, "no target or planned path drawn for the replay"
    page.close()
