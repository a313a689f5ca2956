"""A robot with reaction wheels on the dashboard, in a real browser (Debian's chromium,
headless, driven by Playwright) against `flyalong up` on ports and a prefix of its own: the
mission page of the paper's four phases (approach, circle, stow, restabilize on chaser-wheels,
shortened) plots the wheels' speeds and torques and the carrier's attitude error as it flies,
and its timeline shows the phases, the restabilize's settling among them; the new-mission form
offers `restabilize` and each segment's attitude control (off, hold, slew; `slew_to` with slew).
The network beyond this machine is blocked, and a page that asks for it or throws fails.

Screenshots are kept in runs/test-artifacts/dashboard-wheels/ (or
$FLYALONG_TEST_ARTIFACTS/dashboard-wheels/), replaced on every run."""

from __future__ import annotations

import re

import pytest
import yaml

from services.messages import TERMINAL, load_mission
from tests.support.browser import guarded_page, running, screenshots, status_of
from tests.support.chromium import launched
from tests.support.paths import ROOT
from tests.support.waits import until

pytestmark = [pytest.mark.system, pytest.mark.browser]  # `flyalong up` and chromium

WIDE = {"width": 1280, "height": 800}
MISSION = "four-phases-web"
PHASES = ("approach", "circle", "stow", "restabilize")
WHEEL_COLOURS = ((31, 119, 180), (214, 39, 40), (44, 160, 44))  # plots.js COLORS[0..2]


def four_phases_doc(mission_id: str, rtf: float | str) -> dict:
    """paper-four-phases shortened (an 8 s approach, a 16 s circle; the stow keeps its 20 s),
    at 250 Hz, 50 states a second: ~86 s simulated, the restabilize settling in ~42 s."""
    doc = load_mission(ROOT / "models" / "missions" / "paper-four-phases.yaml").model_dump(
        mode="json", exclude_none=True)
    doc["trajectory"][0]["duration"] = 8.0
    doc["trajectory"][1]["duration"] = 16.0
    doc.update(id=mission_id, realtime_factor=rtf, state_rate_hz=50.0)
    doc["control"]["rate_hz"] = 250.0
    return doc


@pytest.fixture(scope="module")
def system():
    yield from running("wheels")


@pytest.fixture(scope="module")
def browser():
    yield from launched()


@pytest.fixture(scope="module")
def shots():
    yield from screenshots("dashboard-wheels")



@pytest.fixture
def page(browser):
    yield from guarded_page(browser, WIDE)



def phases_text(page) -> str:
    return page.get_by_role("list", name="Phases").inner_text()


def drawn(page, caption: str, colours=WHEEL_COLOURS) -> int:
    """Pixels of a chart's canvas in its series' colours (0 while it has no data drawn)."""
    return page.evaluate("""([caption, colours]) => {
        const fig = [...document.querySelectorAll("figure.chart")].find(
            (f) => f.querySelector("figcaption").innerText.startsWith(caption));
        const canvas = fig && fig.querySelector("canvas");
        if (!canvas) return 0;
        const { data } = canvas.getContext("2d").getImageData(0, 0, canvas.width, canvas.height);
        let n = 0;
        for (let i = 0; i < data.length; i += 4) {
            if (colours.some(([r, g, b]) => Math.abs(data[i] - r) + Math.abs(data[i + 1] - g)
                + Math.abs(data[i + 2] - b) < 60 && data[i + 3] > 200)) n += 1;
        }
        return n;
    }""", [caption, [list(c) for c in colours]])


def test_a_wheeled_missions_page_plots_the_wheels_and_shows_its_phases(system, page, http, shots):
    assert http.post("/missions", json=four_phases_doc(MISSION, 4.0)).status_code == 202
    page.goto(system.api_url + f"/#/missions/{MISSION}")
    until(lambda: status_of(page) == "running", 60, "running")
    # Followed live: the phase flown now, the wheels' plots once their states come.
    until(lambda: "flying now" in phases_text(page), 30, "the phase flown now")
    text = phases_text(page)
    assert all(p in text for p in PHASES), text
    assert "attitude off" in text and "attitude slew" in text, text
    for caption in ("Reaction wheel speeds", "Reaction wheel torques", "Carrier attitude"):
        until(lambda caption=caption: page.locator("figure.chart figcaption", has_text=caption).count() == 1,
              30, f"the {caption} chart")
    page.screenshot(path=str(shots / "wheels-mission-live.png"), full_page=True)
    # Its end: the summary's phases, the restabilize's settling, the wheels' peaks.
    until(lambda: status_of(page) in TERMINAL, 180, "the mission's end")
    m = http.get(f"/missions/{MISSION}").json()
    assert m["status"] == "completed", m
    phases = m["summary"]["phases"]
    assert [p["label"] for p in phases] == list(PHASES)
    restabilize = phases[-1]
    settled = f"settled in {restabilize['settle_time']:.2f} s"
    until(lambda: settled in phases_text(page), 30, "the restabilize's settling on the timeline")
    text = phases_text(page)
    for p in phases:
        assert f"{p['label']}\n" in text or p["label"] in text
        assert f"{p['t_start']:.2f}–{p['t_end']:.2f} s" in text, (p, text)
    assert "flying now" not in text and "not flown" not in text
    assert re.search(r"carrier turned \d+\.\d{3}°", text), text
    wheels = page.get_by_role("region", name="Reaction wheels over the mission").inner_text()
    for w in m["summary"]["wheel_peaks"]:
        assert w["name"] in wheels
    assert "of its top speed" in wheels
    # The plots: the wheels' speeds and torques and the attitude drawn, whole.
    until(lambda: drawn(page, "Reaction wheel speeds") > 200, 30, "the wheel speeds drawn")
    assert drawn(page, "Reaction wheel torques") > 200
    assert drawn(page, "Carrier attitude", ((255, 127, 14),)) > 200  # from its goal: COLORS[4]
    assert page.locator(".plot canvas").count() == 8  # the five of every mission, and three
    page.screenshot(path=str(shots / "wheels-mission-completed.png"), full_page=True)
    page.get_by_role("heading", name="Phases", exact=True).scroll_into_view_if_needed()
    page.screenshot(path=str(shots / "wheels-mission-phases.png"))
    page.locator("figure.chart", has_text="Reaction wheel speeds").scroll_into_view_if_needed()
    page.screenshot(path=str(shots / "wheels-mission-plots.png"))


def test_a_mission_without_wheels_has_no_wheel_plots_and_its_segments_as_phases(system, page, http, shots):
    """The chaser's paper mission (shortened): the spec's segments at their planned times, the
    circle's drift beside it, and no wheel plot."""
    from tests.support.missions import short_paper
    from tests.support.paths import PAPER

    doc = short_paper(load_mission(PAPER)).model_dump(mode="json", exclude_none=True)
    doc.update(id="no-wheels", realtime_factor="Infinity", state_rate_hz=20.0)
    assert http.post("/missions", json=doc).status_code == 202
    until(lambda: http.get("/missions/no-wheels").json()["status"] in TERMINAL, 120, "its end")
    page.goto(system.api_url + "/#/missions/no-wheels")
    until(lambda: "probe back within" in phases_text(page), 30, "the circle's outcome on the timeline")
    text = phases_text(page)
    assert "0.00–8.00 s" in text and "8.00–24.00 s" in text and "24.00–24.50 s" in text, text
    until(lambda: page.locator(".plot canvas").count() == 5, 30, "the plots")
    assert page.locator("figure.chart figcaption", has_text="Reaction wheel").count() == 0
    assert page.get_by_role("region", name="Reaction wheels over the mission").count() == 0
    page.get_by_role("heading", name="Phases", exact=True).scroll_into_view_if_needed()
    page.screenshot(path=str(shots / "no-wheels-phases.png"))


def test_the_form_offers_restabilize_and_the_attitude_modes(system, page, shots):
    page.goto(system.api_url + "/#/new")
    page.get_by_label("Preset").select_option("paper-four-phases")
    segment = page.locator("fieldset.segment")
    until(lambda: segment.count() == 4, 15, "the preset's four segments")
    assert segment.nth(3).locator("legend").first.inner_text() == "Segment 4: restabilize"
    restabilize = segment.nth(3)
    for label in ("Attitude tolerance (deg)", "Rate tolerance (deg/s)", "Longest (s)", "Slew rate (deg/s)"):
        assert restabilize.get_by_label(label).count() == 1, label
    goal = restabilize.locator("fieldset.optional")
    assert goal.locator("legend").inner_text() == "Attitude (x y z w)"
    assert [goal.get_by_label(c, exact=True).input_value() for c in "xyzw"] == ["", "", "", ""]
    assert restabilize.get_by_label("Attitude", exact=True).count() == 0  # always a slew
    # Every other kind: the attitude control, off / hold / slew; slew_to only with slew.
    for i in range(3):
        choice = segment.nth(i).get_by_label("Attitude", exact=True)
        assert choice.locator("option").all_inner_texts() == ["off", "hold", "slew"]
        assert choice.input_value() == "off"
        assert segment.nth(i).locator("legend", has_text="Slew to").count() == 0
    adding = page.get_by_label("Add a segment")
    kinds = adding.locator("option").all_inner_texts()
    assert "restabilize" in kinds and {"approach", "circle", "line", "joints", "hold", "stow"} <= set(kinds)
    circle = segment.nth(1)
    circle.get_by_label("Attitude", exact=True).select_option("slew")
    slew_to = circle.locator("fieldset.optional", has_text="Slew to")
    slew_to.wait_for(timeout=5_000)
    for c, v in zip("xyzw", ("0", "0", "0", "1"), strict=True):
        box = slew_to.get_by_label(c, exact=True)
        box.fill(v)
        box.press("Tab")
    circle.scroll_into_view_if_needed()
    page.screenshot(path=str(shots / "form-attitude-slew.png"))
    restabilize.scroll_into_view_if_needed()
    page.screenshot(path=str(shots / "form-restabilize.png"))
    page.get_by_role("button", name="YAML file").click()
    page.get_by_role("button", name="Copy from the form").click()
    doc = yaml.safe_load(page.get_by_label("Mission (YAML or JSON)").input_value())
    assert doc["trajectory"][1]["attitude"] == "slew" and doc["trajectory"][1]["slew_to"] == [0, 0, 0, 1]
    assert doc["trajectory"][3]["type"] == "restabilize" and "to" not in doc["trajectory"][3]
    # Back to off: slew_to goes (the API refuses it without slew).
    page.get_by_role("button", name="Form", exact=True).click()
    circle.get_by_label("Attitude", exact=True).select_option("off")
    until(lambda: circle.locator("fieldset.optional", has_text="Slew to").count() == 0, 5, "slew_to gone")
    page.get_by_role("button", name="YAML file").click()
    page.get_by_role("button", name="Copy from the form").click()
    doc = yaml.safe_load(page.get_by_label("Mission (YAML or JSON)").input_value())
    assert doc["trajectory"][1]["attitude"] == "off" and "slew_to" not in doc["trajectory"][1]
    # A restabilize added to the chaser's mission: the new segment's own fields.
    page.get_by_role("button", name="Form", exact=True).click()
    adding.select_option("restabilize")
    page.get_by_role("button", name="Add", exact=True).click()
    until(lambda: segment.count() == 5, 5, "the added segment")
    assert segment.nth(4).locator("legend").first.inner_text() == "Segment 5: restabilize"
    assert segment.nth(4).get_by_label("Attitude tolerance (deg)").count() == 1
