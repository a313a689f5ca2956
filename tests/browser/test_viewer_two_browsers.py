"""One viewer, two browsers (Debian's chromium, headless, software WebGL, driven by Playwright):
each page's playback and mission are its own. A viewer service on a bus of its own; the test
streams two live missions whose arm swings with time. Pausing one page holds its picture while
the other keeps moving live; scrubbing one to a time leaves the other's time running; picking
another mission in one leaves the other on its own.

Screenshots are kept in the test's tmp folder (the path is printed) to look at."""

from __future__ import annotations

import math
import os
import re
import subprocess
import sys
import threading
import time

import pytest

from services.bus import Bus, BusConfig
from services.client import wait_for_services
from services.messages import MissionSpec, RobotState
from tests.support.browser import (  # noqa: F401 - browser: a fixture
    VIEWPORT,
    browser,
    changed,
    dismiss_webgl_notice,
    grab,
    on_page,
)
from tests.support.system import ROOT, free_port, stop_process

pytestmark = [pytest.mark.system, pytest.mark.browser]  # a viewer process, chromium

RATE = 10.0  # states a second, at real time (few: each is a frame a software-rendered page draws)
T_TEXT = re.compile(r"t = (\d+\.\d+) s")


def joints(t: float) -> list[float]:
    """The arm swings (a 4 s period): each moment has a pose of its own on screen."""
    return [0.9 * math.sin(1.6 * t), 0.5 * math.sin(1.1 * t), -0.6 * math.cos(1.3 * t), 0.0,
            0.7 * math.sin(0.9 * t), 0.0]


class Streams:
    """Live missions streaming their states at real time from a thread, until stopped."""

    def __init__(self, bus: Bus) -> None:
        self.bus, self.stop = bus, threading.Event()
        self.publishers: dict[str, object] = {}
        self.started: dict[str, float] = {}
        self.lock = threading.Lock()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def add(self, mission_id: str) -> None:
        spec = MissionSpec.model_validate({
            "id": mission_id, "initial": {"joints": [0.0] * 6},
            "trajectory": [{"type": "hold", "duration": 600}], "state_rate_hz": RATE})
        self.bus.put(self.bus.keys.mission(mission_id, "spec"), spec)
        with self.lock:
            self.publishers[mission_id] = self.bus.publisher(self.bus.keys.mission(mission_id, "state"))
            self.started[mission_id] = time.monotonic()

    def _run(self) -> None:
        sent: dict[str, int] = {}
        while not self.stop.is_set():
            with self.lock:
                live = list(self.publishers.items())
            for mission_id, publish in live:
                n = sent.get(mission_id, 0)
                t = n / RATE
                if time.monotonic() - self.started[mission_id] >= t:
                    publish(RobotState(mission_id=mission_id, seq=n, t=t, base={"position": [0, 0, 0]},
                                       base_twist=[0.0] * 6, q=joints(t), dq=[0.0] * 6,
                                       ee={"position": [2, 0, 0]}, ee_ref={"position": [2, 0, 0]},
                                       err_pos=0.0, err_rot=0.0, momentum=[0.0] * 6, com=[0, 0, 0],
                                       sigma_min=0.3))
                    sent[mission_id] = n + 1
            time.sleep(0.002)

    def close(self) -> None:
        self.stop.set()
        self.thread.join(timeout=5)
        for publish in self.publishers.values():
            publish.close()  # type: ignore[attr-defined]


@pytest.fixture()
def viewer():
    """A viewer service process on a bus of its own (this test holds the seed session)."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    port, prefix = free_port(), "twobrowsers"
    env = {**os.environ, "FLYALONG_ZENOH_CONNECT": endpoint, "FLYALONG_PREFIX": prefix,
           "FLYALONG_VIEWER_PORT": str(port), "PYTHONPATH": str(ROOT)}
    with Bus(BusConfig(connect=(endpoint,), prefix=prefix).seed()) as bus:
        proc = subprocess.Popen([sys.executable, "-m", "services.cli", "service", "viewer"], env=env,
                                cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        try:
            wait_for_services(bus, ("viewer",), timeout=30)
            streams = Streams(bus)
            try:
                yield streams, f"http://127.0.0.1:{port}"
            finally:
                streams.close()
        finally:
            stop_process(proc)


def status(page) -> str:
    """The status panel's text (its first line names the mission shown)."""
    return page.locator("p", has_text=" — ").first.inner_text()


def shown_time(page) -> float:
    match = T_TEXT.search(status(page))
    assert match, status(page)
    return float(match.group(1))


def time_box(page):
    row = page.locator("label", has_text="Time (s)").locator(
        "xpath=ancestor::div[contains(@class, 'mantine-Flex-root')][1]")
    return row.locator("input").last


def test_each_browser_pauses_scrubs_and_picks_its_own_mission(browser, viewer, tmp_path):  # noqa: F811
    streams, url = viewer
    # Both pages opened and set before the missions start: a software-rendered page opens (and
    # answers clicks) slowly while a scene moves in it.
    pages = {name: browser.new_page(viewport=VIEWPORT, device_scale_factor=0.5) for name in ("one", "two")}
    one, two = pages["one"], pages["two"]
    try:
        for page in pages.values():
            page.goto(url)
        for page in pages.values():  # two software-rendered pages opening at once: slow
            page.get_by_text("Mission", exact=True).first.wait_for(timeout=120_000)
        for page in pages.values():
            dismiss_webgl_notice(page)
        # Only the arm moves: the base, the probe's point and the system's centre of mass stay
        # where they are, so the lines (a point each) and the drift axes hold still.
        streams.add("swing-one")
        for page in pages.values():
            on_page(lambda page=page: "swing-one — " in status(page) and "● live" in status(page)
                    and shown_time(page) > 1.0, 90, "the live mission on each page")

        # Pause one: its time and its picture hold; the other goes on live, its arm swinging.
        one.get_by_role("button", name="Pause", exact=True).click(force=True)
        on_page(lambda: "paused ·" in status(one), 60, "page one paused")
        held = shown_time(one)
        one_1, two_1 = grab(one, tmp_path / "one-paused-1.png"), grab(two, tmp_path / "two-live-1.png")
        t2_1 = shown_time(two)
        time.sleep(1.5)
        one_2, two_2 = grab(one, tmp_path / "one-paused-2.png"), grab(two, tmp_path / "two-live-2.png")
        t2_2 = shown_time(two)
        assert shown_time(one) == held and "paused ·" in status(one)
        assert "● live" in status(two) and t2_2 > t2_1 + 1.0, (t2_1, t2_2)
        still, moved = changed(one_1, one_2).sum(), changed(two_1, two_2).sum()
        print(f"\nscreenshots in {tmp_path}: paused page {still} px changed, live page {moved} px")
        assert moved > 800, "the live page's robot did not move"
        assert still < moved / 20, "the paused page's picture moved"

        # Scrub one to 0.5 s (a pose of its own): the other's time runs on live.
        box = time_box(one)
        box.fill("0.5")
        box.press("Enter")
        on_page(lambda: abs(shown_time(one) - 0.5) < 0.02, 60, "page one at 0.5 s")
        before = shown_time(two)
        time.sleep(1.0)
        after = shown_time(two)
        assert "● live" in status(two) and after > before + 0.5 and after > 2.0, (before, after)
        assert abs(shown_time(one) - 0.5) < 0.02
        at_half = grab(one, tmp_path / "one-at-0.5s.png")
        assert changed(at_half, one_2).sum() > 800, "page one's robot not drawn at the scrubbed time"

        # A second mission: neither page switches (the first still streams); page one picks it.
        streams.add("swing-two")
        for page in pages.values():
            on_page(lambda page=page: page.get_by_role("cell", name="swing-two", exact=True).count(),
                    60, "the second mission listed")
        one.get_by_label("Mission", exact=True).click()
        one.get_by_role("option", name="swing-two", exact=True).click()
        on_page(lambda: "swing-two — " in status(one), 60, "page one on the second mission")
        time.sleep(1.0)
        assert "swing-one — " in status(two) and "● live" in status(two)
        assert two.get_by_label("Mission", exact=True).input_value() == "swing-one"
        assert one.get_by_label("Mission", exact=True).input_value() == "swing-two"
        grab(one, tmp_path / "one-second-mission.png")
        grab(two, tmp_path / "two-first-mission.png")
    finally:
        for page in pages.values():
            page.close()
