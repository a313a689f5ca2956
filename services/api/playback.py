"""The playback viewer: one viser viewer inside the API process, started on the first "play in
the viewer" and kept, into which each request loads a recording (it plays from its start,
with the viewer's Play / Pause / speed / scrub controls). Separate from the live viewer, whose
GUI every browser shares: replaying there would take the screen of whoever watches a live
mission. FLYALONG_PLAYBACK_PORT chooses its port (default: a free one), the viewer's
FLYALONG_VIEWER_HOST its address."""

from __future__ import annotations

import threading
from dataclasses import dataclass
from pathlib import Path

from services.settings import Settings


class PlaybackError(RuntimeError):
    pass


@dataclass
class Playing:
    url: str
    recording: str  # the file's name
    missions: list[str]  # as the viewer lists them


class Playback:
    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.app = None  # services.viewer.app.ViewerApp, once started
        self.now: Playing | None = None

    def play(self, path: Path) -> Playing:
        with self.lock:
            app = self._viewer()
            views = app.open_recording(path)
            if not views:
                raise PlaybackError(f"{path.name}: the viewer cannot read it")
            self.now = Playing(app.url, path.name, views)
            return self.now

    def _viewer(self):
        if self.app is None:
            # Imported here: viser and the meshes cost only an API that plays something.
            from services.viewer.app import PortInUse, ViewerApp
            from services.viewer.config import load_viewer_config
            from services.viewer.model import ViewerModel

            host = load_viewer_config().host
            port = Settings.from_env().PLAYBACK_PORT
            try:
                self.app = ViewerApp(ViewerModel(), host, port, title="Flyalong playback").start()
            except PortInUse as err:
                raise PlaybackError(f"FLYALONG_PLAYBACK_PORT: {err}") from None
        return self.app

    def close(self) -> None:
        with self.lock:
            if self.app is not None:
                self.app.close()
                self.app = None
