"""The browser tests' page helpers: Debian's chromium as a module fixture (`browser`), a
dashboard's Flyalong and its screenshots' folder (fixtures' bodies), a page with the network
beyond this machine blocked, a mission page's status and a number as the dashboard writes it, a
page on the viewer, its notices dismissed and its boxes set, and screenshots compared pixel by
pixel within the scene."""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path
from urllib.parse import urlparse

import numpy as np
import pytest
from PIL import Image

from tests.support.chromium import launched
from tests.support.paths import ROOT
from tests.support.system import System
from tests.support.waits import until

VIEWPORT = {"width": 1280, "height": 800}
SCENE = (0, 0, 860, 800)  # the canvas left of the GUI panel (x0, y0, x1, y1)


@pytest.fixture(scope="module")
def browser():
    yield from launched()


def running(prefix: str, timeout: float = 120, **env: str) -> Iterator[System]:
    """`flyalong up` on ports and a key prefix of its own (and `env` in its environment), for
    as long as the generator runs."""
    s = System(prefix=prefix, **env)
    s.start(timeout=timeout)
    yield s
    s.stop()


def screenshots(name: str) -> Iterator[Path]:
    """runs/test-artifacts/<name>/ (or $FLYALONG_TEST_ARTIFACTS/<name>/), emptied: this run's
    screenshots only, kept after it."""
    artifacts = Path(os.environ.get("FLYALONG_TEST_ARTIFACTS") or ROOT / "runs" / "test-artifacts")
    folder = artifacts / name
    folder.mkdir(parents=True, exist_ok=True)
    for old in folder.glob("*.png"):
        old.unlink()
    yield folder
    print(f"\ndashboard screenshots in {folder}")


def guarded_page(browser, viewport: dict, allow: tuple[str, ...] = ("status of 404",)) -> Iterator:
    """A page (a fixture's body) with the network beyond this machine blocked; what it asked
    for there, threw or logged as an error fails the test, but for errors naming any of `allow`
    (a 404: a file not there yet; a form's test adds the 422 of what it submits wrong)."""
    ctx = browser.new_context(viewport=viewport)
    outside: list[str] = []
    errors: list[str] = []

    def route(r) -> None:
        host = urlparse(r.request.url).hostname
        if host in ("127.0.0.1", "localhost") or r.request.url.startswith(("data:", "blob:")):
            r.continue_()
        else:
            outside.append(r.request.url)
            r.abort()

    ctx.route("**/*", route)
    p = ctx.new_page()
    p.on("pageerror", lambda e: errors.append(f"page error: {e}"))
    p.on("console", lambda m: errors.append(f"console {m.type}: {m.text}")
         if m.type == "error" and not any(a in m.text for a in allow) else None)
    yield p
    ctx.close()
    assert not outside, f"the page asked for URLs beyond this machine: {outside}"
    assert not errors, "\n".join(errors)


def status_of(page) -> str:
    """The status badge of a mission's page."""
    return page.locator(".head-badges .badge").first.inner_text().strip()


def sig(v: float, digits: int) -> str:
    """As format.js's num() writes a number between 1e-3 and 1e5."""
    return f"{float(f'{v:.{digits}g}'):g}"


def open_viewer(browser, url: str, scale: float = 1.0):
    """A page on the viewer; `scale` < 1 renders fewer pixels (software WebGL is slow)."""
    page = browser.new_page(viewport=VIEWPORT, device_scale_factor=scale)
    page.goto(url)
    page.get_by_text("Mission", exact=True).first.wait_for(timeout=30_000)
    return page


def dismiss_webgl_notice(page) -> None:
    notice = page.locator(".mantine-Notification-root").filter(has_text="Software WebGL")
    try:
        notice.first.wait_for(timeout=5_000)
        notice.first.locator("button").first.click()
    except Exception:
        pass  # no notice (hardware WebGL): nothing to dismiss


def on_page(check, timeout: float, what: str):
    """waits.until, asking the page 4 times a second: a software-rendered page answers slowly
    and each question costs it time."""
    return until(check, timeout, what, poll=0.25)


def set_checkbox(page, label: str, value: bool, tries: int = 3) -> None:
    """Click until the box shows `value`: a busy software-rendered page can drop a click."""
    box = page.get_by_label(label, exact=True)
    for _ in range(tries):
        if box.is_checked() == value:
            return
        box.click(force=True)
        try:
            on_page(lambda: box.is_checked() == value, 8, f"{label} = {value}")
            return
        except AssertionError:
            continue
    raise AssertionError(f"could not set {label} to {value}")


def grab(page, path: Path, settle: float = 1.2) -> np.ndarray:
    """A screenshot as an array in CSS pixels (whatever the page's pixel ratio)."""
    page.wait_for_timeout(settle * 1000)  # software WebGL draws a few frames a second
    page.screenshot(path=str(path))
    image = Image.open(path).convert("RGB").resize((VIEWPORT["width"], VIEWPORT["height"]))
    return np.asarray(image, dtype=np.int16)


def changed(a: np.ndarray, b: np.ndarray, threshold: int = 40) -> np.ndarray:
    """Pixels that differ clearly (sum of channel differences) within the scene area."""
    x0, y0, x1, y1 = SCENE
    return np.abs(a[y0:y1, x0:x1] - b[y0:y1, x0:x1]).sum(axis=2) > threshold
