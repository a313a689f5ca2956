"""The viewer's render loop renders at its full rate only while a browser is connected: with
nobody watching it renders twice a second (the missions' CPU is not spent on a scene nobody
sees), and a browser that connects is drawn for at once, then at the full rate."""

from __future__ import annotations

import time

import pytest

from services.viewer.app import UNWATCHED_FPS, ViewerApp
from services.viewer.model import ViewerModel
from tests.support.system import free_port
from tests.support.viser_client import WireClient
from tests.support.waits import until

pytestmark = pytest.mark.system  # a real viser server on a port, and a websocket client


def test_renders_slowly_unwatched_and_at_full_rate_once_a_browser_connects():
    app = ViewerApp(ViewerModel(), port=free_port(), fps=30.0)
    renders: list[float] = []
    draw = app.render

    def counted() -> None:
        renders.append(time.monotonic())
        draw()

    app.render = counted  # type: ignore[method-assign]
    app.start()
    client = None
    try:
        time.sleep(1.5)
        unwatched = len(renders)
        assert 1 <= unwatched <= 1.5 * UNWATCHED_FPS + 1
        client = WireClient(f"ws://127.0.0.1:{app.port}")
        connected = time.monotonic()
        until(lambda: any(t > connected for t in renders), 2.0, "a render for the new browser")
        assert min(t for t in renders if t > connected) - connected < 0.3  # not the next slow tick
        time.sleep(1.0)
        watched = sum(1 for t in renders if t > connected + 0.2)
        assert watched >= 12, f"{watched} renders in 0.8 s with a browser connected (cap 30/s)"
    finally:
        if client is not None:
            client.close()
        app.close()
