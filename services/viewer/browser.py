"""One browser on the viewer: its own GUI, scene and watch (services.viewer.model.Watch).

viser gives each connected browser a client handle with a GUI and a scene of its own; a
`Browser` builds the panels and the scene there when it connects, and each render draws the
frame of its own watch (its mission, at its play head's time, in its world). What the browsers
share is computed once per render (`Memo`): the lists and the problems, the lines and the plots
of a mission at a time, the poses of a state (services.viewer.scene).
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable, Hashable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import viser

from . import mission as ms
from . import model as m
from . import panel as p
from .scene import SceneDriver

if TYPE_CHECKING:
    from .app import ViewerApp

SEEK_HOLD = 0.6  # s after a person moved the time slider before the render sets it again


class RateMeter:
    """Events per second over the last second (bounded: at most `cap` times kept)."""

    def __init__(self, cap: int = 4096) -> None:
        self.times: deque[float] = deque(maxlen=cap)
        self.total = 0

    def tick(self, now: float, n: int = 1) -> None:
        """`n` events at `now`."""
        self.times.extend((now,) * min(n, self.times.maxlen or n))
        self.total += n

    def rate(self, now: float) -> float:
        while self.times and self.times[0] < now - 1.0:
            self.times.popleft()
        return float(len(self.times))


class Memo:
    """Values the browsers share within one render: each computed by the first that asks."""

    def __init__(self) -> None:
        self.values: dict[Hashable, Any] = {}

    def get(self, key: Hashable, make: Callable[[], Any]) -> Any:
        if key not in self.values:
            self.values[key] = make()
        return self.values[key]

    def clear(self) -> None:
        self.values.clear()


class Browser:
    """A connected browser's panels, scene and watch; `close` lets them go."""

    def __init__(self, app: ViewerApp, client: viser.ClientHandle) -> None:
        self.app, self.client, self.model = app, client, app.model
        self.watch = self.model.watch()
        # Built in two windows of messages (the server's event loop woken once for each, not
        # once a message): the panels first, shown as soon as the page has them, then the
        # scene, whose meshes a browser without a GPU takes seconds to load.
        with client.atomic():
            self.gui = p.build_panel(client.gui)
        with client.atomic():
            self.scene = SceneDriver(client.scene)
            self.preload_error: Exception | None = None  # the app logs it
            try:
                self.scene.preload()
            except Exception as err:  # a broken default model: missions that use it will say so
                self.preload_error = err
        self.plotter = p.Plotter(client.gui, client.atomic, self.gui.plots, self.gui.plots_panel)
        self.draws = RateMeter()  # robot poses sent to this browser
        self._last_key: tuple | None = None
        self._last_clearance: tuple | None = None
        self._version = -1
        self._user_seek = 0.0
        self._follow: np.ndarray | None = None
        self._plan_id = 0
        self._plan_obj: object = None
        self._coverage_key: tuple | None = None
        self._lines = p.Debounce(0.2)
        self._texts = p.Debounce(0.25)
        self._plots = p.Debounce(0.5)
        # Its controls as its watch starts (the default's play head may run at another speed).
        speed = p.speed_label(self.watch.playhead.speed)
        if speed in self.gui.speed.options:
            self.gui.speed.value = speed
        self.gui.world.value = self.watch.world
        self.gui.recording_status.content = app.recording_note
        self.set_recordings(app.recording_options())
        self._wire_callbacks()

    def close(self) -> None:
        self.model.unwatch(self.watch)

    # ---- GUI callbacks (viser's thread pool)

    def _wire_callbacks(self) -> None:
        h, model, w = self.gui, self.model, self.watch

        @h.mission.on_update
        def _(e: viser.GuiEvent) -> None:
            if e.client is not None and h.mission.value in model.missions:
                model.select(h.mission.value, watch=w)
                self._version = -1

        @h.transport.on_click
        def _(e: viser.GuiEvent) -> None:
            model.control({"Play": "play", "Pause": "pause", "Live": "live"}[h.transport.value], watch=w)

        @h.time.on_update
        def _(e: viser.GuiEvent) -> None:
            if e.client is not None:
                self._user_seek = time.monotonic()
                model.control("seek", float(h.time.value), watch=w)

        @h.speed.on_update
        def _(e: viser.GuiEvent) -> None:
            if e.client is not None:
                model.control("speed", float(h.speed.value.rstrip("×")), watch=w)

        @h.camera.on_update
        def _(e: viser.GuiEvent) -> None:
            self._follow = None

        @h.world.on_update
        def _(e: viser.GuiEvent) -> None:
            model.set_world(h.world.value, watch=w)
            self._lines.last = -1e18  # the lines in the new world now
            self._last_clearance = None

        for name, box in h.toggles.items():
            box.on_update(lambda e, name=name, box=box: self._toggle(name, box.value))

        @h.refresh_button.on_click
        def _(e: viser.GuiEvent) -> None:
            self.app.refresh_recordings()

        @h.open_button.on_click
        def _(e: viser.GuiEvent) -> None:
            path = self.app.recording_path(h.recordings.value)
            if path is not None:
                self.open_recording(path)

        @h.upload.on_upload
        def _(e: viser.GuiEvent) -> None:
            f = h.upload.value
            self.open_recording(f.content, name=f.name)

    def _toggle(self, name: str, value: bool) -> None:
        s = self.scene
        if name == "joint_frames":
            s.set_joint_frames(value)
        elif name == "robot":
            s.set_robot_visible(value)
        elif name == "target":
            s.set_target_visible(value)
        else:
            setattr(s.layers, name, value)
            self._lines.last = -1e18  # redraw the lines now
            self._last_clearance = None

    def open_recording(self, source: Path | bytes, name: str | None = None) -> list[str]:
        """A recording opened from this browser: shown here, from its start."""
        views = self.app.load(source, name, self.watch, self.note)
        self._version = -1
        return views

    def note(self, text: str) -> None:
        self.gui.recording_status.content = text

    def set_recordings(self, options: tuple[str, ...]) -> None:
        if tuple(self.gui.recordings.options) != options:
            self.gui.recordings.options = options

    # ---- rendering (the render thread)

    def render(self, memo: Memo) -> None:
        f = self.model.frame(self.watch)
        # One window of messages a frame: the browser applies it at once, and viser's event loop
        # is woken once for it (not once a message).
        with self.client.atomic():
            self._draw_robot(f)
            self._draw_target(f)
            self._draw_coverage(f, memo)
            if f.clearance != self._last_clearance:
                self.scene.draw_clearance(f.clearance)
                self._last_clearance = f.clearance
            if self._lines():
                self._draw_lines(f, memo)
            self._follow_camera(f)
            if self._texts():
                self._update_texts(f, memo)
            if self._plots():
                self._update_plots(memo)

    def _draw_robot(self, f: m.Frame) -> None:
        if f.robot is None or f.state is None:
            if self._last_key is not None:
                self.scene.hide_robot()
                self._last_key = None
            return
        if f.key == self._last_key:
            return
        try:
            self.scene.show_robot(f.robot, f.ee_frame, f.robot_digest)
        except Exception as err:  # the model (robot) loaded for states but not for drawing
            self.model.general_problem("robot", f"cannot draw robot {f.robot!r}: {err}")
            return
        if self._last_key is None:
            self.scene.set_robot_visible(self.scene.layers.robot)
        self.scene.draw_state(f.state)
        self._last_key = f.key
        self.draws.tick(time.monotonic())

    def _draw_target(self, f: m.Frame) -> None:
        try:
            self.scene.show_target(f.target_model, f.target_position, f.target_rotation,
                                   f.target_digest)
        except Exception as err:
            self.model.general_problem("target", f"cannot draw target {f.target_model!r}: {err}")
            self.scene.target_key = (f.target_model, f.target_position, None)  # not again each frame

    def _draw_coverage(self, f: m.Frame, memo: Memo) -> None:
        """The face coloured by looks: new colours only when another update is out at the play
        head (or the target moved); the colours of as many updates computed once for all."""
        key = (f.coverage, f.target_position)
        if key == self._coverage_key:
            return
        self._coverage_key = key
        region, colours = memo.get(("coverage", f.coverage), lambda: self.model.coverage(
            f.coverage[0], f.t)) if f.coverage else (None, None)
        self.scene.draw_coverage(region, colours, f.target_position, f.target_rotation)

    def _draw_lines(self, f: m.Frame, memo: Memo) -> None:
        w = self.watch
        ov = memo.get(("overlays", f.view_id, f.t, f.world),
                      lambda: self.model.overlays(f.t, watch=w))
        if ov is None:
            return
        v = self.model.missions.get(f.view_id) if f.view_id else None
        plan = v.plan if v is not None else None
        if plan is not self._plan_obj:
            self._plan_obj, self._plan_id = plan, self._plan_id + 1
        self.scene.draw_overlays(ov, f.state, self._plan_id)

    def _follow_camera(self, f: m.Frame) -> None:
        mode = self.gui.camera.value
        if mode == p.CAMERAS[0] or f.state is None:
            return
        point = f.state[ms.EE] if mode == p.CAMERAS[1] else f.state[ms.BASE_COM]
        if self._follow is not None and np.allclose(point, self._follow, atol=1e-4):
            return
        cam = self.client.camera
        offset = np.asarray(cam.position) - np.asarray(cam.look_at)
        if self._follow is None:  # just switched on: come closer to what is followed
            offset = offset / max(np.linalg.norm(offset), 1e-9) * 3.0
        cam.look_at = point
        cam.position = point + offset
        self._follow = point.copy()

    def _update_texts(self, f: m.Frame, memo: Memo) -> None:
        h, model, now = self.gui, self.model, time.monotonic()
        v = model.missions.get(f.view_id) if f.view_id else None
        views = memo.get("listing", model.listing)
        if model.version != self._version:  # the list, a status or a problem changed
            self._version = model.version
            options = tuple(x.view_id for x in views) or (p.NONE,)
            if tuple(h.mission.options) != options:
                h.mission.options = options
            if f.view_id is not None and h.mission.value != f.view_id:
                h.mission.value = f.view_id
        text = memo.get("problems", lambda: p.problems_markdown(model))
        if text != h.problems.content:
            h.problems.content = text
            h.problems.visible = bool(text)
        texts = ((h.missions, memo.get("missions", lambda: p.missions_markdown(views))),
                 (h.status, p.status_markdown(f, v)))
        for handle, content in texts:
            if handle.content != content:  # send only what changed
                handle.content = content
        if f.span is not None:
            lo, hi = f.span
            hi = max(hi, lo + 0.01)
            if h.time.min != lo or h.time.max != hi:
                h.time.min, h.time.max = lo, hi
            if now - self._user_seek > SEEK_HOLD:  # not while someone drags it
                h.time.value = float(min(max(round(f.t, 2), lo), hi))
        h.stats.content = self.app.stats(self.draws.rate(now))

    def _update_plots(self, memo: Memo) -> None:
        w = self.watch
        v = self.model.missions.get(w.selected) if w.selected else None
        key = ("plots", w.selected, v.states_received if v is not None else 0)
        pl = memo.get(key, lambda: self.model.plots(watch=w))
        if pl is not None:
            self.plotter.update(pl)
