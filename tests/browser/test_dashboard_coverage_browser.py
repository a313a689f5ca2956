"""The coverage on the dashboard, in a real browser (Debian's chromium, headless, driven by
Playwright) against `flyalong up` on ports and a prefix of its own: the paper mission's page
(paper-circle carries the face under its circle as its coverage region), flown at 4x real time,
shows the share looked at so far while it flies (the SSE stream's `event: coverage`), then the
Coverage panel's figures equal to the summary's, the verdict, the required share and the heat
map (coverage.png, drawn by the API from the recording) loaded; the API's coverage.csv holds the
summary's figures; Compare puts it beside a mission without a coverage. The network beyond this
machine is blocked, and a page that asks for it or throws fails.

Screenshots are kept in runs/test-artifacts/dashboard-coverage/ (or
$FLYALONG_TEST_ARTIFACTS/dashboard-coverage/), replaced on every run."""

from __future__ import annotations

import csv
import io

import pytest

from services.messages import TERMINAL, load_mission
from tests.support.browser import (  # noqa: F401 - browser: a fixture
    browser,
    guarded_page,
    running,
    screenshots,
    sig,
    status_of,
)
from tests.support.paths import PAPER
from tests.support.waits import until

pytestmark = [pytest.mark.system, pytest.mark.browser]  # `flyalong up` and chromium

WIDE = {"width": 1280, "height": 900}
MISSION, PLAIN = "paper-cov-web", "paper-plain-web"


def paper_doc(mission_id: str, **changes) -> dict:
    doc = load_mission(PAPER).model_dump(mode="json", exclude_none=True)
    doc.update(id=mission_id, **changes)
    return doc


@pytest.fixture(scope="module")
def system():
    yield from running("covweb")


@pytest.fixture(scope="module")
def shots():
    yield from screenshots("dashboard-coverage")



@pytest.fixture
def page(browser):  # noqa: F811 - the imported fixture
    yield from guarded_page(browser, WIDE)




def loaded(img) -> bool:
    return img.evaluate("i => i.complete && i.naturalWidth > 0")


def test_the_paper_missions_coverage_live_then_as_the_summary_says(system, page, http, shots):
    assert http.post("/missions", json=paper_doc(MISSION, realtime_factor=4)).status_code == 202
    page.goto(system.api_url + f"/#/missions/{MISSION}")
    panel = page.locator("section.coverage-card")
    panel.wait_for(timeout=30_000)
    assert "95.0 %" in panel.locator("[data-figure=required]").inner_text()
    # While it flies: the share so far, from the collision check's updates (85 s at 4x: ~21 s).
    # (past the approach, on the circle: a share above zero)
    until(lambda: ("So far:" in panel.inner_text() and "So far: 0.00 %" not in panel.inner_text())
          or status_of(page) in TERMINAL, 60, "the live share")
    assert status_of(page) not in TERMINAL, "the mission ended before the page showed a live share"
    live = panel.inner_text()
    assert "within spec, after" in live and "sensor samples" in live, live
    panel.screenshot(path=str(shots / "coverage-live.png"))
    until(lambda: status_of(page) in TERMINAL, 120, "the mission's end")
    m = http.get(f"/missions/{MISSION}").json()
    assert m["status"] == "completed", m
    c = m["summary"]["coverage"]
    assert c["verdict"] == "not-covered" and 0 < c["within_spec_percent"] < 95  # one circle: an annulus
    # The panel's figures: the summary's, as written there.
    figure = lambda name: panel.locator(f"[data-figure={name}]").inner_text().strip()  # noqa: E731
    until(lambda: panel.locator("[data-figure=within]").count() == 1, 30, "the summary's figures")
    assert figure("within") == f"{c['within_spec_percent']:.2f} %"
    assert figure("any-look") == f"{c['any_look_percent']:.2f} %"
    assert figure("mean") == sig(c["mean_looks"], 4)
    assert figure("least") == str(c["least_looks"])
    assert figure("required") == f"{c['required']:.1f} %"
    assert panel.locator(".badge").inner_text() == "NOT COVERED"
    assert "coverage-not-covered" in panel.locator(".badge").get_attribute("class")
    assert f"{c['samples']:,} samples" in panel.inner_text()
    # The heat map, drawn by the API from the recording once the recorder has closed it.
    img = panel.locator("img.coverage-map")
    until(lambda: img.count() == 1, 60, "the heat map's image")
    until(lambda: loaded(img), 60, "coverage.png loaded")
    assert img.evaluate("i => i.naturalWidth") > 600
    page.wait_for_timeout(300)
    panel.scroll_into_view_if_needed()
    panel.screenshot(path=str(shots / "coverage-panel.png"))
    page.screenshot(path=str(shots / "coverage-mission.png"), full_page=True)
    # The files: coverage.csv among the downloads, holding the summary's figures.
    assert page.get_by_role("link", name="Coverage samples (coverage.csv)").count() == 1
    rows = list(csv.DictReader(io.StringIO(http.get(m["links"]["coverage_csv"]).text)))
    assert len(rows) == c["samples"]
    looked = sum(int(r["looks"]) > 0 for r in rows)
    assert 100 * looked / len(rows) == pytest.approx(c["within_spec_percent"], abs=1e-9)
    assert sum(int(r["looks"]) for r in rows) / len(rows) == pytest.approx(c["mean_looks"], rel=1e-12)


def test_compare_puts_the_coverage_beside_a_mission_without_one(system, page, http, shots):
    doc = paper_doc(PLAIN, realtime_factor="Infinity")
    doc.pop("coverage")
    assert http.post("/missions", json=doc).status_code == 202
    until(lambda: http.get(f"/missions/{PLAIN}").json()["status"] in TERMINAL, 120, "the plain mission's end")
    assert "coverage" not in http.get(f"/missions/{PLAIN}").json()["links"]["plots"]
    until(lambda: http.get(f"/missions/{MISSION}").json()["status"] in TERMINAL, 120, "the coverage mission")
    c = http.get(f"/missions/{MISSION}/summary").json()["coverage"]
    page.goto(system.api_url + f"/#/compare?ids={MISSION},{PLAIN}")
    table = page.locator("div.table-wrap[aria-label='Key numbers']")
    table.wait_for(timeout=30_000)
    row = table.locator("tr", has=page.locator("th", has_text="Coverage")).first
    until(lambda: "NOT COVERED" in row.inner_text(), 30, "the coverage row")
    cells = row.locator("td")
    assert cells.nth(0).locator("[data-figure=within]").inner_text() == f"{c['within_spec_percent']:.2f} %"
    assert cells.nth(1).inner_text().strip() == "none asked"
    looks = table.locator("tr", has=page.locator("th", has_text="Looks per sample")).locator("td")
    assert looks.nth(0).inner_text().strip() == f"{sig(c['mean_looks'], 4)} / {c['least_looks']}"
    maps = page.locator("section", has=page.get_by_role("heading", name="Coverage heat maps"))
    img = maps.locator("img.coverage-map")
    until(lambda: img.count() == 1 and loaded(img), 60, "the heat map in Compare")
    table.scroll_into_view_if_needed()
    page.screenshot(path=str(shots / "coverage-compare.png"), full_page=True)
