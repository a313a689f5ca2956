"""The viewer's GUI panel (viser): missions, playback, view options, plots, recordings.

Each browser has a GUI of its own (built on viser's `client.gui`): its mission, its play head,
its world, its layers and its camera. Programmatic updates of an input also fire its callback,
with no client: callbacks act only on events a person caused (`event.client is not None`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from contextlib import AbstractContextManager
from dataclasses import dataclass

import numpy as np
import viser
import viser.uplot as up

from . import mission as ms
from . import model as m
from .playback import SPEEDS
from .world import WORLDS

NONE = "(no mission yet)"
NO_RECORDINGS = "(none found)"
PANEL_WIDTH = 420  # px: the 3D canvas keeps 860 of a 1280 px wide window
PLOT_TABS = (("joints", "Joints"), ("drift", "Base drift"), ("clearance", "Clearance"))
# A robot with reaction wheels has two tabs more, while its mission is shown.
WHEEL_TABS = (("wheels", "Wheels"), ("attitude", "Attitude"))
# viser's page holds its WebGL canvas at 5 % opacity until the environment map (the metals'
# reflections) is decoded, which in a browser without a GPU (software WebGL) takes 5-15 s after
# the page opens: the scene stayed dark that long. Drawn at once instead, lit by the default
# lights; the reflections appear when the map is ready.
CANVAS_STYLE = "<style>canvas { opacity: 1 !important; }</style>"
CAMERAS = ("Free orbit", "Follow probe", "Follow base")
JOINT_COLOURS = ("#e6194b", "#3cb44b", "#ffe119", "#4363d8", "#f58231", "#911eb4", "#46f0f0",
                 "#f032e6", "#bcf60c", "#fabebe")


def speed_label(s: float) -> str:
    return f"{s:g}×"


def _series(labels: list[str], colours: list[str]) -> tuple:
    return (up.Series(label="t (s)"),
            *(up.Series(label=lab, stroke=c, width=1.5) for lab, c in zip(labels, colours, strict=True)))


def x_scale(t0: float, t1: float) -> dict:
    """x in seconds (not unix time) over exactly [t0, t1]. The range is set from here, again
    whenever the data grows: left to uPlot in the browser, a growing chart kept the x range it
    had when it was created (or when the browser re-created it), showing only its first seconds."""
    return {"x": up.Scale(time=False, range=(float(t0), float(t1)))}


@dataclass
class Handles:
    mission: viser.GuiDropdownHandle
    status: viser.GuiMarkdownHandle
    problems: viser.GuiMarkdownHandle
    missions: viser.GuiMarkdownHandle
    transport: viser.GuiButtonGroupHandle
    time: viser.GuiSliderHandle
    speed: viser.GuiDropdownHandle
    camera: viser.GuiDropdownHandle
    world: viser.GuiDropdownHandle
    toggles: dict[str, viser.GuiCheckboxHandle]
    recordings: viser.GuiDropdownHandle
    open_button: viser.GuiButtonHandle
    refresh_button: viser.GuiButtonHandle
    upload: viser.GuiUploadButtonHandle
    recording_status: viser.GuiMarkdownHandle
    stats: viser.GuiMarkdownHandle
    plots: dict[str, object]  # chart name -> the container it is drawn in
    plots_panel: object = None  # the panel of the plots' tabs (viser's PanelHandle)


def build_panel(gui: viser.GuiApi) -> Handles:
    """The panels on `gui`: a browser's own (`client.gui`)."""
    gui.configure_theme(control_width="large", dark_mode=True, show_share_button=False,
                        brand_color=(230, 160, 40))
    # Docked, not floating: the 3D canvas is the rest of the window, so no panel covers the
    # robot or the target, and the plots get a panel of their own below the controls, in
    # view at 1280x800 (a floating panel put them below the fold and hid part of the target).
    gui.main_panel.dock_right()
    gui.main_panel.set_width(PANEL_WIDTH)
    problems = gui.add_markdown("", visible=False)
    # The mission shown and its playback, without folders around them: at 1280x800 the top
    # panel then holds them and the first rows of the Missions list.
    mission = gui.add_dropdown("Mission", (NONE,), initial_value=NONE)
    status = gui.add_markdown("Waiting for a mission on the bus ...")
    transport = gui.add_button_group("Play", ("Play", "Pause", "Live"))
    time_slider = gui.add_slider("Time (s)", min=0.0, max=1.0, step=0.01, initial_value=0.0)
    speed = gui.add_dropdown("Speed", tuple(speed_label(s) for s in SPEEDS),
                             initial_value=speed_label(1.0))
    with gui.add_folder("Missions"):
        missions = gui.add_markdown("")
    with gui.add_folder("View"):
        camera = gui.add_dropdown("Camera", CAMERAS, initial_value=CAMERAS[0])
        world = gui.add_dropdown("World", WORLDS, initial_value=WORLDS[0],
                                 hint="In orbit: the target's LVLH frame, or the inertial frame "
                                      "that coincides with it at t = 0 (LVLH turns at n in it)")
        toggles = {
            "robot": gui.add_checkbox("Robot", True),
            "target": gui.add_checkbox("Target", True),
            "joint_frames": gui.add_checkbox("Joint frames", False,
                                             hint="The positioning modules: a frame at each joint axis"),
            "path": gui.add_checkbox("Planned path", True),
            "trace": gui.add_checkbox("Probe trace", True),
            "drift": gui.add_checkbox("Base drift", True,
                                      hint="Carrier CoM trail, attitude axes at start (dim) and now"),
            "clearance": gui.add_checkbox("Closest pair", True),
        }
    with gui.add_folder("Recordings", expand_by_default=False):
        recordings = gui.add_dropdown("File", (NO_RECORDINGS,))
        refresh_button = gui.add_button("Refresh list")
        open_button = gui.add_button("Open")
        upload = gui.add_upload_button("Upload MCAP ...", mime_type=".mcap,application/octet-stream")
        recording_status = gui.add_markdown("")
    stats = gui.add_markdown("")
    gui.add_html(CANVAS_STYLE)
    # The plots (added once there is data to show, Plotter): one tab each.
    plots_panel = gui.add_panel()
    plots = {name: plots_panel.add_tab(title) for name, title in PLOT_TABS}
    plots_panel.dock_below(gui.main_panel)
    return Handles(mission, status, problems, missions, transport, time_slider, speed, camera, world,
                   toggles,
                   recordings, open_button, refresh_button, upload, recording_status, stats, plots,
                   plots_panel)


class Plotter:
    """The uPlot charts, each created on its first data (at least two samples) and created
    again when its series change (another robot). A robot with reaction wheels adds the
    Wheels and Attitude tabs to the plots' panel while its mission is shown."""

    def __init__(self, gui: viser.GuiApi, atomic: Callable[[], AbstractContextManager],
                 containers: dict[str, object], panel: object = None) -> None:
        self.gui, self.atomic, self.containers, self.panel = gui, atomic, containers, panel
        self.charts: dict[str, tuple[tuple[str, ...], viser.GuiUplotHandle]] = {}
        self.wheel_tabs: dict[str, object] = {}

    def _wheel_tabs(self, show: bool) -> bool:
        """Add (or remove) the wheels' tabs; whether they are there."""
        if self.panel is None:
            return False
        if show and not self.wheel_tabs:
            self.wheel_tabs = {name: self.panel.add_tab(title) for name, title in WHEEL_TABS}  # type: ignore[attr-defined]
            self.containers.update(self.wheel_tabs)
        elif not show and self.wheel_tabs:
            for name, tab in self.wheel_tabs.items():
                self.charts.pop(name, None)
                self.containers.pop(name, None)
                tab.remove()  # type: ignore[attr-defined]
            self.wheel_tabs = {}
        return bool(self.wheel_tabs)

    def show(self, name: str, order: float, title: str, labels: tuple[str, ...], colours: list[str],
             data: tuple[np.ndarray, ...]) -> None:
        if len(data[0]) < 2 or data[0][-1] <= data[0][0]:
            return
        have = self.charts.get(name)
        scales = x_scale(data[0][0], data[0][-1])
        if have is not None and have[0] == labels:
            with self.atomic():
                if have[1].scales != scales:
                    have[1].scales = scales
                have[1].data = data
            return
        if have is not None:
            have[1].remove()
        with self.containers[name]:  # type: ignore[attr-defined]
            chart = self.gui.add_uplot(data, _series(list(labels), colours), title=title,
                                              scales=scales, aspect=1.8, order=order)
        self.charts[name] = (labels, chart)

    def update(self, pl: m.Plots) -> None:
        n = pl.joints_deg.shape[1]
        labels = tuple(f"q{i + 1}" for i in range(n))
        self.show("joints", 1.0, "Joint angles (deg)", labels,
                  [JOINT_COLOURS[i % len(JOINT_COLOURS)] for i in range(n)], (pl.t, *pl.joints_deg.T))
        self.show("drift", 2.0, "Base attitude drift (deg)", ("roll", "pitch", "yaw", "angle"),
                  ["#e6194b", "#3cb44b", "#4363d8", "#aaaaaa"], (pl.t, *pl.drift_deg.T))
        self.show("clearance", 3.0, "Clearance (mm)", ("clearance", "margin"), ["#3cb44b", "#e6194b"],
                  (pl.clearance_t, pl.clearance_mm, np.full(len(pl.clearance_t), pl.margin_mm)))
        wheeled = pl.wheel_rates is not None and pl.attitude_error_deg is not None
        if self._wheel_tabs(wheeled) and wheeled:
            assert pl.wheel_rates is not None and pl.attitude_error_deg is not None
            k = pl.wheel_rates.shape[1]
            self.show("wheels", 4.0, "Reaction wheel speeds (rad/s)", pl.wheel_names,
                      [JOINT_COLOURS[i % len(JOINT_COLOURS)] for i in range(k)], (pl.t, *pl.wheel_rates.T))
            self.show("attitude", 5.0, "Carrier attitude: angle from its goal (deg)", ("from goal",),
                      ["#f58231"], (pl.t, pl.attitude_error_deg))


VERDICT_MARKS = {"safe": "✔", "clearance-violated": "⚠", "collision": "✖", "unchecked": "?"}


def verdict_label(verdict: str) -> str:
    """The outcome's collision verdict as the viewer writes it, in the status and the list
    alike; `unchecked` is its own word and mark, never a kind of safe."""
    return f"{VERDICT_MARKS.get(verdict, '')} {verdict}".strip()


def mode_label(f: m.Frame, v: ms.MissionView) -> str:
    if f.mode == "playing":
        return f"▶ playing {speed_label(f.speed)}"
    if f.mode == "paused":
        return "paused"
    if f.streaming:
        return "● live"
    # Live on a mission that is over: its newest state, which is its end.
    return "● live · mission over" if v.source == "live" else "● end of recording"


def status_markdown(f: m.Frame, v: ms.MissionView | None) -> str:
    if v is None:
        return "Waiting for a mission on the bus ..."
    verdict = f", verdict **{verdict_label(v.verdict_text)}**" if v.verdict_text else ""
    # A replay's events are the recording's: their words ("at real-time factor 1") are about
    # the flight then, not about the pace of the replay (below).
    detail = (f" ({'as recorded: ' if v.replay else ''}{v.status_detail})" if v.status_detail else "")
    lines = [f"**{v.view_id}**{' (replay)' if v.replay else ''} — {v.status}{verdict}{detail}"]
    mode = mode_label(f, v)
    if f.span is not None:
        # A restabilize ends the mission once the carrier has settled: the plan's is the longest.
        longest = v.plan is not None and any(seg.type == "restabilize" for seg in v.plan.segments)
        duration = f" of {'up to ' if longest else ''}{v.plan.duration:.1f}" if v.plan is not None else ""
        lines.append(f"{mode} · t = {f.t:.2f} s (received {f.span[1]:.2f}{duration} s)")
    else:
        lines.append(f"{mode} · no states yet")
    if f.pace is not None:
        what = "replayed" if v.replay else "arriving"
        lines.append(f"states {what} at {f.pace:.3g}× real time")
    if f.state is not None:
        lines.append(f"tracking error {f.state[ms.ERR_POS] * 1e3:.3g} mm, "
                     f"{np.degrees(f.state[ms.ERR_ROT]):.3g}° · σmin {f.state[ms.SIGMA]:.3g}")
    if f.clearance is not None:
        lines.append(f"closest {f.clearance[4][0]} / {f.clearance[4][1]}: {ms.format_mm(f.clearance[2])}")
    if f.state is not None:
        lines += wheel_lines(f.state, v)
    return "  \n".join(lines)


def wheel_lines(row: np.ndarray, v: ms.MissionView) -> list[str]:
    """A wheeled robot's state as the status says it: the phase (the segment flown, its place
    in the plan, its attitude control), the carrier's attitude error, and each reaction wheel's
    speed in rad/s and in % of its top speed. Nothing for a robot without wheels."""
    robot = v.robot
    wheels = robot.wheel_columns if robot is not None else None
    if robot is None or wheels is None or len(row) != robot.columns:
        return []
    out = []
    phase = v.phase(row)
    if phase is not None:
        where = f" ({phase.number} of {phase.of})" if phase.number is not None else ""
        control = f", attitude {phase.attitude}" if phase.attitude else ""
        out.append(f"phase **{_escape(phase.label)}**{where}{control}")
    error = float(row[wheels.attitude_error])
    goal = v.attitude_from_goal(row[None, :])
    from_goal = format_deg(math.degrees(float(goal[0]))) if goal is not None else "?"
    if math.isnan(error):
        out.append(f"attitude control off · {from_goal} from the start attitude")
    else:
        out.append(f"attitude error {format_deg(math.degrees(error))} · {from_goal} from its goal")
    rates = row[wheels.rates]
    limits = np.asarray(robot.wheel_rate_limit, float)
    speeds = " · ".join(f"{w:.3g}" for w in rates)
    if len(limits) == len(rates) and (limits > 0).all():
        shares = " · ".join(f"{abs(w) / top * 100:.2g}" for w, top in zip(rates, limits, strict=True))
        out.append(f"wheels {speeds} rad/s ({shares} % of top speed)")
    else:
        out.append(f"wheels {speeds} rad/s")
    return out


def format_deg(angle: float) -> str:
    """An attitude error in degrees, readable from 1e-5 deg (settled) to tens of degrees."""
    return f"{angle:.3g}°" if abs(angle) >= 1e-3 or angle == 0 else f"{angle:.2e}°"


def missions_markdown(views: list[ms.MissionView]) -> str:
    if not views:
        return ""
    rows = ["| mission | source | status | verdict | states |", "|---|---|---|---|---|"]
    for v in views:
        source = "replay" if v.replay else v.source
        verdict = verdict_label(v.verdict_text) if v.verdict_text else "-"
        rows.append(f"| {v.view_id} | {source} | {v.status} | {verdict} | {v.states_received} |")
    return "\n".join(rows)


def problems_markdown(model: m.ViewerModel) -> str:
    lines = []
    with model.lock:  # the bus thread adds problems as this reads them
        for v in model.listing():
            for p in v.problems.values():
                if p.what == "failed":
                    continue  # a failed mission is its status, not a stream problem
                lines.append(f"- **{v.view_id}** · {p.what}: {_escape(p.text)}"
                             + (f" (×{p.count})" if p.count > 1 else ""))
        for p in model.problems.values():
            lines.append(f"- {p.what}: {_escape(p.text)}" + (f" (×{p.count})" if p.count > 1 else ""))
    if not lines:
        return ""
    return "### ⚠ Stream problems\n" + "\n".join(lines[-12:])


def _escape(text: str) -> str:
    text = text if len(text) < 400 else text[:400] + " ..."
    return text.replace("|", "\\|").replace("<", "&lt;").replace("*", "\\*").replace("_", "\\_")


class Debounce:
    """True at most every `period` seconds."""

    def __init__(self, period: float, clock: Callable[[], float] = time.monotonic) -> None:
        self.period, self.clock, self.last = period, clock, -1e18

    def __call__(self) -> bool:
        now = self.clock()
        if now - self.last >= self.period:
            self.last = now
            return True
        return False
