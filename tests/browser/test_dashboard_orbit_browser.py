"""A mission in orbit on the dashboard, in a real browser (Debian's chromium, headless, driven by
Playwright) against `flyalong up` on ports and a prefix of its own: the page of the paper's
fly-in (shortened: the fly-in, then a 5 s hold) shows the orbit, the fly-in's figures as the
summary gives them and its path in LVLH drawn from GET /missions/{id}/orbit (the hold point,
the station, the burns, the corridor and the keep-out circle where that path puts them); the
new-mission form has the orbit's fields, and a bad altitude comes back beside its field. The
network beyond this machine is blocked, and a page that asks for it or throws fails.

Screenshots are kept in runs/test-artifacts/dashboard-orbit/ (or
$FLYALONG_TEST_ARTIFACTS/dashboard-orbit/), replaced on every run."""

from __future__ import annotations

import math

import pytest
import yaml

from services.messages import TERMINAL, load_mission
from tests.support.browser import (  # noqa: F401 - browser: a fixture
    browser,
    guarded_page,
    running,
    screenshots,
    sig,
    status_of,
)
from tests.support.paths import ROOT
from tests.support.waits import until

pytestmark = [pytest.mark.system, pytest.mark.browser]  # `flyalong up` and chromium

WIDE = {"width": 1280, "height": 900}
MISSION = "fly-in-web"


def fly_in_doc(mission_id: str) -> dict:
    """paper-fly-in with a 5 s hold after the fly-in instead of the arm's deployment: 205 s
    simulated at 100 Hz, as fast as it goes (~15 s here)."""
    doc = load_mission(ROOT / "models" / "missions" / "paper-fly-in.yaml").model_dump(
        mode="json", exclude_none=True)
    doc["trajectory"] = [doc["trajectory"][0], {"type": "hold", "duration": 5.0}]
    doc.update(id=mission_id, realtime_factor="Infinity")
    return doc


@pytest.fixture(scope="module")
def system():
    yield from running("orbitweb")


@pytest.fixture(scope="module")
def shots():
    yield from screenshots("dashboard-orbit")



@pytest.fixture
def page(browser):  # noqa: F811 - the imported fixture
    yield from guarded_page(browser, WIDE)


@pytest.fixture
def form_page(browser):  # noqa: F811
    """A page whose console may say that the API refused what the test submits (422)."""
    yield from guarded_page(browser, WIDE, allow=("status of 404", "status of 422"))




def centre(box) -> tuple[float, float]:
    return box["x"] + box["width"] / 2, box["y"] + box["height"] / 2


def test_a_fly_ins_page_shows_its_figures_and_its_path_in_lvlh(system, page, http, shots):
    assert http.post("/missions", json=fly_in_doc(MISSION)).status_code == 202
    page.goto(system.api_url + f"/#/missions/{MISSION}")
    panel = page.locator("section.orbit-card")
    panel.wait_for(timeout=30_000)
    until(lambda: status_of(page) in TERMINAL, 180, "the mission's end")
    m = http.get(f"/missions/{MISSION}").json()
    assert m["status"] == "completed", m
    fly = m["summary"]["fly_in"]
    view = http.get(f"/missions/{MISSION}/orbit").json()
    path = view["path"]
    assert view["orbit"]["altitude_km"] == 400 and path is not None
    # The figures, as the summary gives them.
    until(lambda: "as flown" in panel.inner_text(), 30, "the summary's fly-in")
    text = panel.inner_text()
    period = view["orbit"]["period"] / 60
    assert f"400 km up · period {period:.2f} min" in text and "92.56 min" in text, text
    assert "mean motion n = 0.0011314 rad/s" in text, text
    assert "LVLH (fixed in LVLH: Earth-pointing)" in text and "turning with LVLH" in text, text
    assert f"{sig(fly['delta_v'] * 1000, 4)} mm/s in {len(fly['burns'])} burns" in text, text
    assert f"{sig(fly['propellant'] * 1000, 3)} g" in text, text
    assert f"within {sig(fly['arrival_error'] * 1000, 3)} mm and " in text, text
    assert f"inside: widest {fly['widest_deg']:.1f}° of 15°" in text, text
    closest = f"clear: closest {fly['closest_to_target']:.2f} m to the target's centre of mass"
    assert f"{closest}, sphere 1.5 m" in text, text
    burns = page.get_by_role("region", name="Burns").locator("tbody tr")
    assert burns.count() == len(fly["burns"]) == 4
    assert burns.nth(0).locator("td").nth(0).inner_text() == "0.0"
    # The plot: its path with every sample, the burns, the corridor and the keep-out circle.
    plot = page.get_by_role("img", name="The fly-in's path in LVLH")
    plot.wait_for(timeout=10_000)
    line = plot.locator("polyline.com-path")
    assert len(line.get_attribute("points").split()) == len(path["t"]) == 401
    assert plot.locator("g.burn").count() == 4
    assert plot.locator("polygon.corridor").count() == 1 and plot.locator("circle.keep-out").count() == 1
    # Where they are drawn: the line starts at the hold point and ends at the station, along-track
    # to the right and radial up (the hold point 20 m behind: left of the station, level with it).
    start = [float(v) for v in line.get_attribute("points").split()[0].split(",")]
    end = [float(v) for v in line.get_attribute("points").split()[-1].split(",")]
    hold = plot.locator("circle.hold-point")
    station = plot.locator("rect.station")
    assert math.dist(start, (float(hold.get_attribute("cx")), float(hold.get_attribute("cy")))) < 0.2
    sx = float(station.get_attribute("x")) + 6
    sy = float(station.get_attribute("y")) + 6
    assert math.dist(end, (sx, sy)) < 0.2
    assert start[0] < sx - 300 and abs(start[1] - sy) < 1
    # One scale on both axes: the keep-out circle's radius is 1.5 m on the along-track scale.
    per_metre = (sx - start[0]) / 20.0
    radius = float(plot.locator("circle.keep-out").get_attribute("r"))
    assert radius == pytest.approx(1.5 * per_metre, rel=1e-3)
    burn1 = centre(plot.locator("g.burn circle").nth(0).bounding_box())
    assert math.dist(burn1, centre(hold.bounding_box())) < 1.0  # the first burn at the hold point
    panel.scroll_into_view_if_needed()
    page.screenshot(path=str(shots / "fly-in-mission.png"), full_page=True)
    plot.scroll_into_view_if_needed()
    plot.screenshot(path=str(shots / "fly-in-lvlh-plot.png"))
    panel.screenshot(path=str(shots / "fly-in-panel.png"))


def test_the_forms_orbit_fields_and_a_bad_altitude_beside_its_field(system, form_page, shots):
    page = form_page
    page.goto(system.api_url + "/#/new")
    page.get_by_label("Preset").select_option("paper-fly-in")
    section = page.locator("section", has=page.get_by_role("heading", name="Orbit and motion"))
    altitude = section.get_by_label("Altitude (km)")
    until(lambda: altitude.count() == 1 and altitude.input_value() == "400", 15, "the preset's orbit")
    assert section.get_by_label("The target on a circular orbit").is_checked()
    assert section.get_by_label("Carrier at the start").input_value() == "turning with LVLH"
    assert section.get_by_label("Target attitude").input_value() == "lvlh"
    # A tumbling target: its rate's fields; a residual velocity; both in the file.
    section.get_by_label("Target attitude").select_option("tumbling")
    tumble = section.locator("fieldset", has_text="Tumbling rate")
    tumble.wait_for(timeout=5_000)
    for c, v in zip("xyz", ("0.02", "0.03", "-0.02"), strict=True):
        box = tumble.get_by_label(c, exact=True)
        box.fill(v)
        box.press("Tab")
    residual = section.locator("fieldset", has_text="Residual velocity")
    residual.get_by_label("x", exact=True).fill("1")
    residual.get_by_label("x", exact=True).press("Tab")
    section.scroll_into_view_if_needed()
    page.screenshot(path=str(shots / "form-orbit.png"))
    page.get_by_role("button", name="YAML file").click()
    page.get_by_role("button", name="Copy from the form").click()
    doc = yaml.safe_load(page.get_by_label("Mission (YAML or JSON)").input_value())
    assert doc["orbit"] == {"altitude_km": 400}
    assert doc["target"]["attitude"] == {"tumbling": {"rate_deg_s": [0.02, 0.03, -0.02]}}
    assert doc["initial"]["relative_velocity_mm_s"] == [1, "", ""]  # the API names the blanks
    assert doc["initial"]["carrier_rate_deg_s"] == "lvlh"
    page.get_by_role("button", name="Form", exact=True).click()
    for c in "yz":
        residual.get_by_label(c, exact=True).fill("0")
        residual.get_by_label(c, exact=True).press("Tab")
    # A bad altitude: refused by the API, its message beside the field.
    altitude.fill("50")
    altitude.press("Tab")
    page.get_by_role("button", name="Submit").click()
    error = section.locator("#f-orbit-altitude-km-err")
    until(lambda: error.is_visible(), 15, "the altitude's error")
    assert "greater than or equal to 150" in error.inner_text()
    assert altitude.get_attribute("aria-invalid") == "true"
    assert "1 field to fix" in page.locator(".problem").inner_text()
    section.scroll_into_view_if_needed()
    page.screenshot(path=str(shots / "form-orbit-bad-altitude.png"))
    # Out of orbit: its fields go, and so does the carrier's LVLH (it needs an orbit).
    section.get_by_label("The target on a circular orbit").uncheck()
    until(lambda: section.get_by_label("Altitude (km)").count() == 0, 5, "the altitude gone")
    assert section.get_by_label("Carrier at the start").input_value() == "at rest in inertial space"
    section.get_by_label("Carrier at the start").select_option("a rate (deg/s)")
    rate = section.locator("fieldset", has_text="Carrier rate")
    rate.wait_for(timeout=5_000)
    assert [rate.get_by_label(c, exact=True).input_value() for c in "xyz"] == ["0", "0", "0"]
