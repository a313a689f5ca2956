"""The dashboard in a real browser: Debian's chromium, headless, driven by Playwright, against
`flyalong up` (every service its own process) on ports and a prefix of its own. Every page runs
with the network beyond this machine blocked, and a test fails if a page asks for anything
there or throws.

Screenshots are kept as the tests' artifacts in runs/test-artifacts/dashboard/ (or
$FLYALONG_TEST_ARTIFACTS/dashboard/), replaced on every run; with FLYALONG_DOCS_SCREENSHOTS=1
the README's docs/dashboard.png is taken again."""

from __future__ import annotations

import os
import re
import threading
from pathlib import Path
from urllib.parse import urljoin, urlparse

import httpx
import pytest
import yaml

from services.messages import TERMINAL, load_mission
from tests.support.browser import status_of
from tests.support.chromium import launched
from tests.support.missions import short_paper
from tests.support.paths import PAPER, ROOT
from tests.support.system import System
from tests.support.waits import until

pytestmark = [pytest.mark.system, pytest.mark.browser]  # `flyalong up` and chromium

WIDE = {"width": 1280, "height": 800}
STATES_SHOWN = "/\\d+ states shown/.test(document.body.innerText)"  # a mission page's plots have data
NARROW = {"width": 390, "height": 844}


@pytest.fixture(scope="module")
def system():
    s = System(prefix="dashboard")
    s.start(timeout=120)
    yield s
    s.stop()


@pytest.fixture(scope="module")
def browser():
    yield from launched()


@pytest.fixture(scope="module")
def shots():
    """The screenshots' folder, kept after the run (a tmp folder is gone three runs later)."""
    folder = Path(os.environ.get("FLYALONG_TEST_ARTIFACTS") or ROOT / "runs" / "test-artifacts") / "dashboard"
    folder.mkdir(parents=True, exist_ok=True)
    for old in folder.glob("*.png"):  # this run's only: none left from an earlier one
        old.unlink()
    yield folder
    print(f"\ndashboard screenshots in {folder}")



@pytest.fixture(scope="module")
def flown(system, http) -> list[str]:
    """Missions that have completed, newest first: those the tests before flew (the paper one
    of the first), else a short one of its own, so that a test run alone has one too."""
    done = [m["id"] for m in http.get("/missions", params={"status": "completed"}).json()["items"]]
    if not done:
        assert http.post("/missions", json=short_doc("flown")).status_code == 202
        done = [finished(http, "flown")["id"]]
    return done


class Guard:
    """What a page did that it must not: requests beyond this machine, uncaught errors, console
    errors."""

    def __init__(self, context, api_url: str) -> None:
        self.outside: list[str] = []
        self.errors: list[str] = []
        self.api_url = api_url

        def route(r) -> None:
            host = urlparse(r.request.url).hostname
            if host in ("127.0.0.1", "localhost") or r.request.url.startswith(("data:", "blob:")):
                r.continue_()
            else:  # the network to the outside is blocked: the dashboard must not need it
                self.outside.append(r.request.url)
                r.abort()

        context.route("**/*", route)

    def watch(self, page) -> None:
        page.on("pageerror", lambda e: self.errors.append(f"page error: {e}"))
        page.on("console", lambda m: self.errors.append(f"console {m.type}: {m.text}")
                if m.type == "error" and not self.expected(m.text) else None)

    @staticmethod
    def expected(text: str) -> bool:
        # A failed response the page handles itself: the form's 422, a plot before its time.
        return "status of 422" in text or "status of 409" in text or "status of 404" in text

    def check(self) -> None:
        assert not self.outside, f"the page asked for URLs beyond this machine: {self.outside}"
        assert not self.errors, "\n".join(self.errors)


@pytest.fixture
def context(browser, system):
    ctx = browser.new_context(viewport=WIDE)
    guard = Guard(ctx, system.api_url)
    ctx.guard = guard
    yield ctx
    ctx.close()
    guard.check()


@pytest.fixture
def page(context):
    p = context.new_page()
    context.guard.watch(p)
    return p


def shot(page, shots: Path, name: str, full: bool = True) -> Path:
    path = shots / name
    page.screenshot(path=str(path), full_page=full)
    return path


def settled(page, extra: str = "true") -> None:
    """Until the page has what it fetched on screen: a heading, nothing loading or busy, every
    plot drawn (and `extra`, a JS expression, true)."""
    page.wait_for_function(f"""() => {{
        const m = document.getElementById("main");
        return m && m.querySelector("h1") && !m.innerText.includes("Loading…")
            && !m.querySelector("[aria-busy=true]")
            && [...m.querySelectorAll(".plot")].every((p) => p.querySelector("canvas")) && ({extra});
    }}""", timeout=30_000)


def badge(row) -> str:
    return row.locator(".badge").first.inner_text().strip()



def short_doc(mission_id: str, rtf: float | str = "Infinity", **changes) -> dict:
    doc = short_paper(load_mission(PAPER)).model_dump(mode="json", exclude_none=True)
    doc.update(id=mission_id, realtime_factor=rtf, state_rate_hz=20.0, **changes)
    return doc


def finished(http, mission_id: str, timeout: float = 120.0) -> dict:
    return until(lambda: (m := http.get(f"/missions/{mission_id}").json())["status"] in TERMINAL and m,
                 timeout, f"{mission_id} to end")


# ---- the acceptance tests


def test_the_paper_preset_through_the_form_live_to_completed(system, page, shots):
    page.goto(system.api_url + "/")
    page.get_by_role("heading", name="Missions").wait_for()
    page.locator("nav.main").get_by_role("link", name="New mission").click()
    page.get_by_label("Preset").select_option("paper-circle")
    page.get_by_label("Mission id").fill("paper-web")
    page.get_by_label("Real-time factor").fill("inf")
    shot(page, shots, "new-mission.png")
    page.get_by_role("button", name="Submit").click()
    page.wait_for_url("**/#/missions/paper-web", timeout=15_000)
    # Followed live: it flies (and says what it is doing: flying, or held for its check under
    # load), the plots grow.
    until(lambda: status_of(page) == "running", 60, "running")
    doing = page.locator(".head-badges [data-activity]")
    assert until(lambda: doing.count() and doing.get_attribute("data-activity"), 30, "its activity") \
        in ("flying", "waiting-for-check")
    assert doing.inner_text() in ("flying", "waiting for the collision check")
    plots = page.locator("#h-plots")
    first = int(until(lambda: re.search(r"(\d+) states shown · live", plots.inner_text()), 60,
                         "live states").group(1))
    until(lambda: int(re.search(r"(\d+) states shown", plots.inner_text()).group(1)) > first + 20, 60,
             "more states")
    assert page.locator(".plot canvas").count() == 5  # joints, drift, clearance, tracking, torques
    shot(page, shots, "mission-live.png")
    # The table has it, and follows it to its end without a reload.
    page.locator("nav.main").get_by_role("link", name="Missions").click()
    row = page.locator('tr[data-mission="paper-web"]')
    row.wait_for(timeout=10_000)
    page.evaluate("window.notReloaded = true")
    until(lambda: badge(row) == "completed", 180, "completed in the table")
    until(lambda: "SAFE" in row.inner_text() and "1.755" in row.inner_text(), 30, "its numbers")
    assert page.evaluate("window.notReloaded") is True
    shot(page, shots, "missions.png", full=False)
    # Its page: the verdict and the paper's number.
    row.get_by_role("link", name="paper-web").click()
    page.get_by_text("base turned 1.755°").wait_for(timeout=30_000)
    assert page.locator(".verdict-big").inner_text().strip() == "SAFE"
    assert status_of(page) == "completed"
    assert page.locator(".head-badges [data-activity]").count() == 0  # ended: doing nothing
    timeline = page.get_by_role("list", name="Status timeline").inner_text()
    for step in ("accepted", "planned", "running", "completed", "planner/", "kinematics/"):
        assert step in timeline
    until(lambda: "live" not in plots.inner_text()
             and int(re.search(r"(\d+) states shown", plots.inner_text()).group(1)) > 2000, 30,
             "the whole recording plotted")
    assert page.get_by_role("progressbar", name="Simulated time").get_attribute("aria-valuenow") == "85.00"
    settled(page)
    shot(page, shots, "mission-completed.png")
    shot(page, shots, "mission-completed-fold.png", full=False)
    if os.environ.get("FLYALONG_DOCS_SCREENSHOTS"):
        page.screenshot(path=str(ROOT / "docs" / "dashboard.png"), full_page=True,
                        clip={"x": 0, "y": 0, "width": WIDE["width"], "height": 1480})
    # Downloads are links to the API's artifacts.
    recording = page.get_by_role("link", name="Recording (MCAP)")
    assert recording.get_attribute("href") == "/missions/paper-web/recording"


def test_a_negative_radius_shows_the_apis_message_beside_the_field(system, page, http, shots):
    page.goto(system.api_url + "/#/new")
    page.get_by_label("Preset").select_option("paper-circle")
    radius = page.get_by_label("Radius")
    radius.fill("-0.35")
    radius.press("Tab")
    page.get_by_role("button", name="Submit").click()
    error = page.locator("#" + radius.get_attribute("aria-describedby").split()[0])
    until(lambda: error.is_visible() and error.inner_text(), 10, "the radius's error")
    # The API's own words, for the field it names.
    doc = load_mission(PAPER).model_dump(mode="json", exclude_none=True)
    doc["trajectory"][1]["radius"] = -0.35
    problem = http.post("/missions", json=doc).json()
    assert problem["errors"] == [{"field": "trajectory[1].circle.radius",
                                  "message": "Input should be greater than 0"}]
    assert error.inner_text() == "Input should be greater than 0"
    assert radius.get_attribute("aria-invalid") == "true"
    box, err = radius.bounding_box(), error.bounding_box()
    assert abs(err["y"] - (box["y"] + box["height"])) < 40 and abs(err["x"] - box["x"]) < 40, (box, err)
    assert page.url.endswith("#/new")  # nothing was submitted
    radius.scroll_into_view_if_needed()
    shot(page, shots, "bad-radius.png", full=False)
    # Fixed, it goes through.
    radius.fill("0.35")
    radius.press("Tab")
    assert not error.is_visible()


def test_cancel_ends_a_running_mission_as_cancelled(system, page, http, shots):
    assert http.post("/missions", json=short_doc("to-cancel", rtf=1.0)).status_code == 202
    page.goto(system.api_url + "/#/missions/to-cancel")
    until(lambda: status_of(page) == "running", 60, "running")
    page.get_by_role("button", name="Cancel").click()
    until(lambda: status_of(page) == "cancelled", 15, "cancelled on the page")
    m = http.get("/missions/to-cancel").json()
    assert m["status"] == "cancelled" and m["reason"] == "cancelled"
    assert m["sim_time"] < 20  # stopped, not flown to its end (24.5 s)
    assert page.get_by_role("button", name="Cancel").count() == 0
    shot(page, shots, "cancelled.png", full=False)


def test_the_table_updates_while_a_mission_is_submitted_from_the_cli(system, page, tmp_path, shots):
    page.goto(system.api_url + "/#/missions")
    page.get_by_role("status").filter(has_text="● live").wait_for(timeout=15_000)
    page.evaluate("window.notReloaded = true")
    mission = tmp_path / "from-cli.yaml"
    mission.write_text(yaml.safe_dump(short_doc("from-cli")))
    result: dict = {}
    cli = threading.Thread(target=lambda: result.update(
        r=system.run("submit", str(mission), "--rtf", "inf", timeout=180)))
    cli.start()
    try:
        row = page.locator('tr[data-mission="from-cli"]')
        row.wait_for(timeout=90_000)  # a new process's start: slow on a busy machine
        until(lambda: badge(row) == "completed", 120, "completed in the table")
        until(lambda: "SAFE" in row.inner_text(), 30, "its verdict")
    finally:
        cli.join(timeout=180)
    assert result["r"].returncode == 0, result["r"].stderr
    assert page.evaluate("window.notReloaded") is True
    shot(page, shots, "missions-after-cli.png", full=False)


def test_compare_shows_two_missions(system, page, http, shots):
    ids = [m["id"] for m in http.get("/missions", params={"status": "completed"}).json()["items"]][:2]
    for mid, radius in (("compare-a", 0.35), ("compare-b", 0.3))[: 2 - len(ids)]:  # alone: its own
        doc = short_doc(mid, description=mid)
        doc["trajectory"][1]["radius"] = radius
        http.post("/missions", json=doc)
        ids.append(finished(http, mid)["id"])
    page.goto(system.api_url + "/#/missions")
    for mid in ids:
        page.get_by_label(f"Select {mid} to compare").check()
    page.get_by_role("button", name="Compare selected (2)").click()
    page.wait_for_url("**/#/compare?ids=*")
    table = page.locator("table.compare")
    until(lambda: all(mid in table.inner_text() for mid in ids), 15, "both missions in the table")
    text = table.inner_text()
    assert text.count("SAFE") == 2 and "Base drift, circle" in text
    until(lambda: page.locator(".chart canvas").count() == 2, 15, "the two overlaid plots")
    legend = page.locator(".chart").first.inner_text()
    assert all(mid in legend for mid in ids)
    assert page.locator(".range-row").count() == 6  # the chaser's joints
    assert page.locator(".range-row").first.locator(".range-bar").count() == 2
    diff = page.locator("#h-diff").locator("..").inner_text()
    assert "trajectory" in diff or "realtime_factor" in diff  # what the two specs do differently
    settled(page)
    shot(page, shots, "compare.png")


# ---- the other pages, keyboard, both screen sizes, no outside URL


def test_recordings_list_and_play_in_the_viewer(system, page, http, flown, shots):
    page.goto(system.api_url + "/#/recordings")
    page.get_by_text("in /").first.wait_for(timeout=10_000)  # the listing has come
    row = page.locator("tbody tr").filter(has_text=flown[0])
    row.first.wait_for(timeout=10_000)
    name = row.first.locator("th").inner_text().split()[0]
    row.first.get_by_role("button", name=f"Play {name} in the viewer").click()
    link = page.get_by_role("link", name="Open the playback viewer")
    link.wait_for(timeout=60_000)
    url = link.get_attribute("href")
    assert httpx.get(url, timeout=10).status_code == 200
    assert page.locator("iframe.viewer").get_attribute("src") == url  # shown as it was asked for
    assert http.get("/playback").json()["recording"] == name
    shot(page, shots, "recordings.png", full=False)


def test_system_lists_the_services_and_instances(system, page, shots):
    page.goto(system.api_url + "/#/system")
    services = page.get_by_role("heading", name="Services on the bus").locator("..")
    until(lambda: "kinematics" in services.inner_text(), 15, "the services")
    text = services.inner_text()
    for name in ("planner", "kinematics", "monitor", "collision", "recorder", "viewer"):
        assert re.search(rf"{name}\s+1\b", text), text
    api = page.get_by_role("heading", name="This API").locator("..").inner_text()
    assert "prefix dashboard" in api and system.endpoint.removeprefix("tcp/") in api
    assert f"127.0.0.1:{system.viewer_port}" in api
    assert "eclipse-zenoh" in page.get_by_role("heading", name="Versions").locator("..").inner_text()
    shot(page, shots, "system.png", full=False)


@pytest.fixture(scope="module")
def swept(system, http) -> dict:
    """A tiny sweep as submitted: 2 runs of a short mission (on the API's Ray, a local
    instance), the first joint dispersed; `sweep_done` waits for its end."""
    doc = short_paper(load_mission(PAPER), rate_hz=250.0).model_dump(mode="json", exclude_none=True)
    doc["state_rate_hz"] = 20.0
    joint = {"path": "initial.joints_deg[0]", "distribution": "uniform", "low": -1, "high": 1}
    r = http.post("/sweeps", json={"id": "tiny", "description": "two runs", "mission": doc, "runs": 2,
                                   "seed": 4, "dispersions": [joint]})
    assert r.status_code == 202, r.text
    return r.json()


def sweep_done(http, sweep_id: str) -> dict:
    return until(lambda: (w := http.get(f"/sweeps/{sweep_id}").json())["status"] not in ("pending", "running")
                 and w, 180, "the sweep to end")


def test_a_sweep_its_pass_rate_and_its_runs_each_a_mission(system, page, http, swept, shots):
    # Opened while Ray starts and the runs fly: the list follows the sweep to its end by itself.
    page.goto(system.api_url + "/#/sweeps")
    page.evaluate("window.notReloaded = true")
    row = page.locator(f"tr[data-sweep='{swept['id']}']")
    row.wait_for(timeout=15_000)
    page.wait_for_function(f"""() => {{ const r = document.querySelector("tr[data-sweep='{swept['id']}']");
        return r && r.innerText.includes("2 / 2") && r.innerText.includes("100.0%"); }}""", timeout=180_000)
    assert page.evaluate("window.notReloaded") is True
    done = sweep_done(http, swept["id"])
    assert done["status"] == "done" and done["report"]["pass_rate"] == 1.0, done
    runs = done["items"]
    assert swept["base_mission"] in row.inner_text()
    # A bad field in the start form: the API's message, by its path, beside the textarea.
    page.get_by_text("Start a sweep").click()
    page.get_by_label("Sweep YAML").fill("id: bad\nmission: paper-circle\nruns: 2\ndispersions:\n"
                                         '  - {path: "initial.joints[0]", distribution: normal, std: 1}\n')
    page.get_by_role("button", name="Start the sweep").click()
    error = page.locator("#sweep-yaml-err")
    error.get_by_text("dispersions[0].path").wait_for(timeout=10_000)
    assert "no such field" in error.inner_text()
    assert page.get_by_label("Sweep YAML").get_attribute("aria-invalid") == "true"
    shot(page, shots, "sweeps.png")

    row.get_by_role("link", name=swept["id"]).click()
    page.wait_for_url(f"**/#/sweeps/{swept['id']}")
    settled(page, "document.querySelector('img.report')?.complete")
    assert page.locator(".pass-rate").inner_text() == "100.0%"
    assert page.evaluate("document.querySelector('img.report').naturalWidth") > 100  # the PNG came
    dispersions = page.get_by_role("heading", name="Dispersions").locator("..").inner_text()
    assert "initial.joints_deg[0]" in dispersions and "low -1, high 1 · added to the base" in dispersions
    table = page.locator("table.runs tbody tr")
    assert table.count() == 2
    for r, tr in zip(runs, table.all(), strict=True):
        link = tr.get_by_role("link", name=f"#{r['index']}")
        assert link.get_attribute("href") == f"#/missions/{r['mission_id']}"
        assert "SAFE" in tr.inner_text() and f"{r['values']['initial.joints_deg[0]']:.5g}" in tr.inner_text()
    assert page.get_by_role("button", name="Rerun failed (0)").is_disabled()  # none failed
    shot(page, shots, "sweep.png")
    for r in runs:
        page.get_by_label(f"Select run {r['index']} to compare").check()
    page.get_by_role("button", name="Compare selected (2)").click()
    page.wait_for_url("**/#/compare?ids=*")
    assert page.url.endswith(f"#/compare?ids={runs[0]['mission_id']},{runs[1]['mission_id']}")
    page.go_back()
    page.locator("table.runs").get_by_role("link", name="#1").click()
    page.get_by_role("heading", name=runs[1]["mission_id"]).wait_for(timeout=15_000)
    assert status_of(page) == "completed"


def tab_to(page, accessible: str, limit: int = 250) -> None:
    """Press Tab until the focused element's label or text is `accessible` (and its unit)."""
    for _ in range(limit):
        page.keyboard.press("Tab")
        name = page.evaluate("""() => { const e = document.activeElement;
            return (e.labels && e.labels[0] ? e.labels[0].innerText
                    : e.getAttribute('aria-label') || e.innerText || '').trim(); }""")
        name = name.split("\n")[0].strip()
        if name == accessible or name.startswith(f"{accessible} ("):  # "Radius (m)"
            return
    raise AssertionError(f"{accessible!r} cannot be reached with Tab")


def test_keyboard_reaches_everything_a_submission_needs(system, page):
    page.goto(system.api_url + "/")
    page.get_by_role("heading", name="Missions").wait_for()
    page.keyboard.press("Tab")
    assert page.evaluate("document.activeElement.innerText") == "Skip to content"
    tab_to(page, "New mission")
    page.keyboard.press("Enter")
    page.get_by_role("heading", name="New mission").wait_for()
    page.get_by_label("Mission id").wait_for()
    for label in ("Preset", "Mission id", "Real-time factor", "Radius", "Submit"):
        tab_to(page, label)
    # Labelled: every input, select and textarea has an accessible name.
    unlabelled = page.evaluate("""() => [...document.querySelectorAll('input, select, textarea')]
        .filter(e => !(e.labels && e.labels.length) && !e.getAttribute('aria-label'))
        .map(e => e.outerHTML)""")
    assert unlabelled == []


def test_every_page_at_1280x800_and_on_a_phone_with_the_outside_blocked(system, browser, http, flown, swept,
                                                                       shots):
    """Each page, loaded afresh, drawn whole (plots too), at both sizes: no sideways scroll, no
    request beyond this machine, no error; a screenshot of each."""
    sweep_done(http, swept["id"])
    pages = ["#/missions", "#/new", f"#/missions/{flown[0]}", f"#/compare?ids={','.join(flown[:2])}",
             "#/sweeps", f"#/sweeps/{swept['id']}", "#/recordings", "#/system"]
    too_wide = []
    for size, viewport in (("wide", WIDE), ("narrow", NARROW)):
        ctx = browser.new_context(viewport=viewport)
        guard = Guard(ctx, system.api_url)
        try:
            for where in pages:
                page = ctx.new_page()
                guard.watch(page)
                page.goto(system.api_url + "/" + where)
                settled(page, STATES_SHOWN if where.startswith("#/missions/") else "true")
                width = page.evaluate("document.documentElement.scrollWidth")
                if width > viewport["width"] + 1:
                    too_wide.append(f"{where}: {width} px wide on a {viewport['width']} px screen")
                name = where.strip("#/").split("?")[0].replace("/", "-")
                name = name.replace(flown[0], "flown").replace(swept["id"], "tiny")
                shot(page, shots, f"{size}-{name}.png")
                page.close()
        finally:
            ctx.close()
        guard.check()
    assert not too_wide, too_wide


REFERENCE = re.compile(r"""(?:src|href)=["']([^"'#]+)["']|from\s*["']([^"']+)["']"""
                       r"""|import\(["']([^"']+)["']\)""")
URL = re.compile(r"https?://([A-Za-z0-9.-]+)(?::\d+)?")
# What may name another host without the page ever asking it for anything: XML namespaces, and
# the libraries' licence banners (`/*! ... */`, kept as their licences ask).
NAMESPACE = re.compile(r"""(xmlns(:\w+)?=|createElementNS\()["']https?://www\.w3\.org/[^"']*["']""")
BANNER = re.compile(r"/\*!.*?\*/", re.S)


def served_files(http) -> dict[str, str]:
    """Every HTML/JS/CSS file the dashboard is made of, fetched from the API: what `/` loads
    (followed through its imports) and everything under web/public."""
    root = ROOT / "web" / "public"
    paths = {"/"} | {f"/ui/{p.relative_to(root).as_posix()}" for p in root.rglob("*")
                     if p.is_file() and p.suffix in (".html", ".js", ".mjs", ".css", ".svg")}
    dashboard = ("/", "/ui/")  # not the API's /docs, which the page only links to
    seen: dict[str, str] = {}
    todo = list(paths)
    while todo:
        path = todo.pop()
        if path in seen:
            continue
        r = http.get(path, headers={"Accept": "text/html"} if path == "/" else {})
        assert r.status_code == 200, path
        seen[path] = r.text
        for ref in REFERENCE.findall(r.text):
            target = next(x for x in ref if x)
            if target.startswith("/") or target.startswith("."):
                resolved = urlparse(urljoin("http://x" + path, target)).path
                if resolved == "/" or resolved.startswith(dashboard[1]):
                    todo.append(resolved)
    return seen


def test_no_served_page_names_another_host(system, http):
    files = served_files(http)
    assert "/ui/js/app.js" in files and "/ui/vendor/lit-html/lit-html.js" in files
    own = urlparse(system.api_url).hostname
    found = {}
    for path, text in files.items():
        text = NAMESPACE.sub("", BANNER.sub("", text))
        hosts = {h for h in URL.findall(text) if h not in (own, "localhost")}
        if hosts:
            found[path] = sorted(hosts)
    assert not found, f"URLs of other hosts in the served dashboard: {found}"


def test_with_a_token_the_page_asks_for_it_and_keeps_it_in_a_cookie(browser, tmp_path):
    from tests.support.api_process import ApiProcess

    api = ApiProcess(f"sqlite:///{tmp_path / 'api.db'}", token="browser-token").start()
    ctx = browser.new_context(viewport=WIDE)
    guard = Guard(ctx, api.url)
    try:
        page = ctx.new_page()
        guard.watch(page)
        guard.expected = lambda text: "status of 401" in text  # what makes the page ask
        page.goto(api.url + "/")
        dialog = page.get_by_role("dialog", name="API token")
        dialog.wait_for(timeout=15_000)
        dialog.get_by_label("API token").fill("browser-token")
        dialog.get_by_role("button", name="Use the token").click()
        # The table's feed is an EventSource: it sends the cookie, not a header.
        page.get_by_role("status").filter(has_text="● live").wait_for(timeout=15_000)
        page.get_by_text("No missions yet").wait_for(timeout=10_000)
        cookie = next(c for c in ctx.cookies() if c["name"] == "flyalong_token")
        assert cookie["value"] == "browser-token" and cookie["sameSite"] == "Strict"
    finally:
        ctx.close()
        api.stop()
    guard.check()
