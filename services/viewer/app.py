"""The viewer: a viser server drawing a `ViewerModel`, decoupled from the stream.

Whatever the state rate, one render thread wakes at most `fps` times a second and, for each
browser connected (services.viewer.browser: its own GUI, scene and watch), takes the frame of
its watch from the model and draws it only if it changed; the lines redraw at 5 Hz, the plots
and texts at 2-4 Hz. States that arrive between two renders are kept (thinned) in the model's
history and never queued for drawing, so no backlog can build up. With no browser connected
there is nothing to draw: the loop wakes twice a second (a browser that connects gets its
panels and scene at once, and wakes the loop): a viewer nobody watches costs the missions
next to nothing. A browser that leaves lets its panels, scene and watch go.
"""

from __future__ import annotations

import contextlib
import io
import threading
import time
import traceback
from collections.abc import Callable
from pathlib import Path

import viser

from services.bus.logs import log
from services.settings import Settings

from . import model as m
from . import panel as p
from .browser import Browser, Memo, RateMeter
from .config import ViewerConfig
from .recording import RecordingError, find_recordings, load_recording
from .scene import setup_space

__all__ = ["Browser", "PortInUse", "RateMeter", "ViewerApp"]

DEFAULT_FPS = 30.0
UNWATCHED_FPS = 2.0  # renders a second with no browser connected
RECORDINGS_EVERY = 3.0  # s between looks for new recordings (the recorder writes them as missions run)
# From above the carrier's -y side: the arm, the circle over the target's top face, the carrier
# and the target in view, centred in the canvas left of the docked panels.
CAMERA_POSITION = (-0.45, -3.9, 3.2)
CAMERA_LOOK_AT = (1.87, -0.84, 0.0)


class PortInUse(RuntimeError):
    pass


class ViewerApp:
    def __init__(self, model: m.ViewerModel, host: str = "127.0.0.1", port: int = 8080,
                 fps: float = DEFAULT_FPS, recordings: Path | None = None, title: str = "Flyalong") -> None:
        self.model = model
        self.fps = min(max(fps, 1.0), 60.0)
        # Where recordings are: the recorder's folder (FLYALONG_RECORDINGS, else recordings/)
        # and runs/, where `flyalong simulate` leaves one per mission.
        self.recording_dirs = [recordings] if recordings is not None else \
            [Settings.from_env().RECORDINGS, Path("runs")]
        with contextlib.redirect_stdout(io.StringIO()):  # viser's banner: we print the URL ourselves
            self.server = viser.ViserServer(host=host, port=port, label=title, verbose=False)
        if port != 0 and self.server.get_port() != port:
            # viser moves on to the next free port; a URL printed by `flyalong up` would lie.
            got = self.server.get_port()
            self.server.stop()
            raise PortInUse(f"port {port} is in use (viser would have taken {got}); "
                            "set FLYALONG_VIEWER_PORT to a free one")
        self.host, self.port = host, self.server.get_port()
        self.server.initial_camera.position = CAMERA_POSITION
        self.server.initial_camera.look_at = CAMERA_LOOK_AT
        self.server.initial_camera.up = (0.0, 0.0, 1.0)
        setup_space(self.server.scene)
        self.ingest_rate: RateMeter | None = None  # set by the service (states arriving)
        self.backlog = lambda: 0
        self.render_errors = 0
        self.stop_event = threading.Event()
        self._watched = threading.Event()  # set when a browser connects: render now
        self.browsers: dict[int, Browser] = {}  # by viser's client id
        self._browsers_lock = threading.Lock()
        self._memo = Memo()
        self.recording_note = ""  # what the last recording the viewer opened itself said
        self._recordings = p.Debounce(RECORDINGS_EVERY)
        self._recording_paths: dict[str, Path] = {}
        self._recordings_lock = threading.Lock()
        self.server.on_client_connect(self._connected)
        self.server.on_client_disconnect(self._disconnected)
        self.thread = threading.Thread(target=self._loop, name="viewer-render", daemon=True)

    @property
    def url(self) -> str:
        return ViewerConfig(self.host, self.port).url

    def start(self) -> ViewerApp:
        self.thread.start()
        return self

    def close(self) -> None:
        self.stop_event.set()
        self._watched.set()
        if self.thread.is_alive():
            self.thread.join(timeout=5)
        self.server.stop()

    # ---- browsers (viser's thread pool)

    def _connected(self, client: viser.ClientHandle) -> None:
        self.refresh_recordings()
        browser = Browser(self, client)
        if browser.preload_error is not None:
            log("viewer", f"could not preload the default models: {browser.preload_error}")
        with self._browsers_lock:
            if client.client_id in self.browsers:  # not ours to keep twice
                self.browsers[client.client_id].close()
            self.browsers[client.client_id] = browser
        if client.client_id not in self.server.get_clients():  # it left while its GUI was built
            self._disconnected(client)
        self._watched.set()

    def _disconnected(self, client: viser.ClientHandle) -> None:
        with self._browsers_lock:
            browser = self.browsers.pop(client.client_id, None)
        if browser is not None:
            browser.close()

    def watching(self) -> list[Browser]:
        with self._browsers_lock:
            return list(self.browsers.values())

    # ---- recordings

    def refresh_recordings(self) -> None:
        """The Recordings list, looked at again every few seconds by the render loop while a
        browser watches (it said "(none found)" until Refresh was pressed, however many
        missions had been recorded since the viewer started). The file chosen stays chosen
        while it exists."""
        files = [f for d in self.recording_dirs for f in find_recordings(d)]
        paths = {str(f): f for f in files}
        with self._recordings_lock:
            if paths.keys() == self._recording_paths.keys():
                return  # nothing new (the list is sent to the browsers only when it changes)
            self._recording_paths = paths
        options = self.recording_options()
        for b in self.watching():
            b.set_recordings(options)

    def recording_options(self) -> tuple[str, ...]:
        with self._recordings_lock:
            return tuple(self._recording_paths) or (p.NO_RECORDINGS,)

    def recording_path(self, option: str) -> Path | None:
        with self._recordings_lock:
            return self._recording_paths.get(option)

    def open_recording(self, source: Path | bytes, name: str | None = None) -> list[str]:
        """Load a recording (`flyalong view`, the API's playback): its first mission plays from
        the start in every browser that has not picked a mission by hand, and in those to come."""
        def note(text: str) -> None:
            self.recording_note = text
            for b in self.watching():
                b.note(text)
        return self.load(source, name, None, note)

    def load(self, source: Path | bytes, name: str | None, watch: m.Watch | None,
             note: Callable[[str], None]) -> list[str]:
        """Load a recording, shown in `watch` (None: the viewer's own), saying how it went."""
        label = name or (source.name if isinstance(source, Path) else "upload")
        note(f"Opening {label} ...")
        try:
            views = load_recording(self.model, source, name=name, watch=watch)
        except (RecordingError, OSError) as err:
            note(f"**Cannot open {p._escape(label)}**: {p._escape(str(err))}")
            self.model.general_problem("recording", f"{label}: {err}")
            return []
        note(f"Opened {label}: {', '.join(views)}")
        return views

    # ---- rendering

    def _loop(self) -> None:
        next_at = time.monotonic()
        while not self.stop_event.is_set():
            self._watched.clear()
            period = 1.0 / (self.fps if self.browsers else min(self.fps, UNWATCHED_FPS))
            try:
                self.render()
            except Exception as err:  # a drawing bug must not stop the viewer
                self._render_error(err)
            next_at += period
            delay = next_at - time.monotonic()
            if delay < 0:  # late (a slow frame): start afresh, never render a burst
                next_at, delay = time.monotonic(), 0.0
            if self._watched.wait(delay):  # a browser came (or the viewer stops): at once
                next_at = time.monotonic()

    def _render_error(self, err: Exception) -> None:
        self.render_errors += 1
        if self.render_errors <= 3 or self.render_errors % 100 == 0:
            log("viewer", f"render error #{self.render_errors}: "
                + "".join(traceback.format_exception(err)).rstrip())
        self.model.general_problem("render", repr(err))

    def render(self) -> None:
        """One frame for each browser: what they share computed once for all."""
        browsers = self.watching()
        if not browsers:
            return
        self._memo.clear()
        for b in browsers:
            try:
                b.render(self._memo)
            except Exception as err:  # one browser's bug must not stop the others' drawing
                self._render_error(err)
        if self._recordings():
            self.refresh_recordings()

    def stats(self, draws: float) -> str:
        """The stats line of a browser drawing `draws` robot poses a second."""
        def line() -> str:
            rate = self.ingest_rate.rate(time.monotonic()) if self.ingest_rate is not None else 0.0
            return (f"states in {rate:.0f}/s · backlog {self.backlog()} · history "
                    f"{self.model.memory() / 1e6:.1f} MB · {len(self.browsers)} browser"
                    f"{'s' if len(self.browsers) != 1 else ''}</small>")
        return f"<small>render {draws:.0f}/s (cap {self.fps:g}) · " + self._memo.get("stats", line)
