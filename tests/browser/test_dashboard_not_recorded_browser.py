"""A mission no recorder could write, on the dashboard, in a real browser (Debian's chromium,
headless, driven by Playwright) against `flyalong up` whose one recorder is pointed at a file
instead of a directory: the mission page shows the mission's own outcome and, in its Files,
"Not recorded." with the recorder's reason, its recording and text log "not recorded" rather
than "being closed". The network beyond this machine is blocked, and a page that asks for it or
throws fails (the 404 `not-recorded` of the files it asks for is the page's to handle).

Screenshots are kept in runs/test-artifacts/dashboard-not-recorded/ (or
$FLYALONG_TEST_ARTIFACTS/dashboard-not-recorded/), replaced on every run."""

from __future__ import annotations

import httpx
import pytest

from services.messages import load_mission
from tests.support.browser import browser, guarded_page, running, screenshots, status_of  # noqa: F401
from tests.support.missions import short_paper
from tests.support.paths import PAPER
from tests.support.waits import until

pytestmark = [pytest.mark.system, pytest.mark.browser]  # `flyalong up` and chromium

WIDE = {"width": 1280, "height": 900}
MISSION = "not-recorded-web"


@pytest.fixture(scope="module")
def system(tmp_path_factory):
    where = tmp_path_factory.mktemp("not-recorded-web") / "recordings"
    where.write_text("a file, not a directory")
    yield from running("not-recorded-web", FLYALONG_RECORDINGS=str(where))


@pytest.fixture(scope="module")
def shots():
    yield from screenshots("dashboard-not-recorded")


@pytest.fixture
def page(browser):  # noqa: F811 - the module fixture of tests.support.browser
    yield from guarded_page(browser, WIDE)


def test_the_mission_page_says_not_recorded_and_why(system, page, shots):
    doc = short_paper(load_mission(PAPER)).model_dump(mode="json", exclude_none=True)
    doc.update(id=MISSION, realtime_factor="Infinity", state_rate_hz=10.0)
    with httpx.Client(base_url=system.api_url, timeout=30) as http:
        assert http.post("/missions", json=doc).status_code == 202
        m = until(lambda: (m := http.get(f"/missions/{MISSION}").json())["recording"]["state"]
                  == "not-recorded" and m["status"] == "completed" and m, 120, "the end, not recorded")
    page.goto(system.api_url + f"/#/missions/{MISSION}")
    word = page.locator("[data-recording=not-recorded]")
    word.wait_for(timeout=30_000)
    until(lambda: status_of(page) == "completed", 30, "the page's status")
    text = word.inner_text()
    assert text.startswith("Not recorded.") and m["recording"]["reason"] in text, text
    files = page.locator("section", has=page.get_by_role("heading", name="Files")).inner_text()
    assert "Recording (MCAP): not recorded" in files and "Text log (states.csv): not recorded" in files
    assert "being closed" not in files and "Plots (PNG, as flyalong simulate draws them): none" in files
    assert "none: the mission was not recorded" in page.locator("#h-plots").inner_text()
    assert page.get_by_role("button", name="Play the recording in the viewer").count() == 0
    word.scroll_into_view_if_needed()
    page.screenshot(path=str(shots / "not-recorded.png"), full_page=True)
