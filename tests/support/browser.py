"""The browser tests' page helpers: Debian's chromium as a module fixture (`browser`), a page
on the viewer, its notices dismissed and its boxes set, and screenshots compared pixel by pixel
within the scene."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from tests.support.chromium import launched
from tests.support.waits import until

VIEWPORT = {"width": 1280, "height": 800}
SCENE = (0, 0, 860, 800)  # the canvas left of the GUI panel (x0, y0, x1, y1)


@pytest.fixture(scope="module")
def browser():
    yield from launched()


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
