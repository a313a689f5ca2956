"""The play head: which mission time the viewer shows, given the controls and the wall clock.

Three modes. `live` shows the newest state received. `playing` advances the shown time at
`speed` × wall time from where it was put (and turns back to live when it catches up with a
mission still streaming, or stops at the end of one that is over). `paused` holds a time.
Pure: every method takes the wall time and the mission's received span, so it is tested
without clocks or browsers.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

Mode = Literal["live", "playing", "paused"]
SPEEDS = (0.1, 0.25, 0.5, 1.0, 2.0, 5.0, 10.0, 20.0)


@dataclass
class Playhead:
    mode: Mode = "live"
    speed: float = 1.0
    _t: float = 0.0  # the shown time when the mode was last set (not live)
    _wall: float = 0.0  # wall time of that moment

    def time(self, wall: float, t_first: float, t_last: float) -> float:
        """The mission time to show now, within the received span [t_first, t_last]."""
        if self.mode == "live":
            return t_last
        t = self._t
        if self.mode == "playing":
            t += (wall - self._wall) * self.speed
        return min(max(t, t_first), t_last)

    def update(self, wall: float, t_first: float, t_last: float, streaming: bool) -> None:
        """Once per frame: a play head that reached the end goes live (mission still
        streaming) or pauses there (mission over)."""
        if self.mode == "playing" and self._t + (wall - self._wall) * self.speed >= t_last:
            if streaming:
                self.mode = "live"
            else:
                self._hold(t_last, wall, "paused")

    def _hold(self, t: float, wall: float, mode: Mode) -> None:
        self._t, self._wall, self.mode = t, wall, mode

    def play(self, wall: float, t_first: float, t_last: float) -> None:
        if self.mode == "live":
            return
        t = self.time(wall, t_first, t_last)
        if t >= t_last:  # at the end: play again from the start
            t = t_first
        self._hold(t, wall, "playing")

    def pause(self, wall: float, t_first: float, t_last: float) -> None:
        self._hold(self.time(wall, t_first, t_last), wall, "paused")

    def go_live(self) -> None:
        self.mode = "live"

    def seek(self, t: float, wall: float, t_first: float, t_last: float) -> None:
        """Show time t; playing (or live) keeps playing from there, paused stays paused."""
        t = min(max(t, t_first), t_last)
        self._hold(t, wall, "paused" if self.mode == "paused" else "playing")

    def set_speed(self, speed: float, wall: float, t_first: float, t_last: float) -> None:
        if speed <= 0:
            raise ValueError("speed must be > 0")
        if self.mode == "playing":  # re-anchor, so the shown time does not jump
            self._hold(self.time(wall, t_first, t_last), wall, "playing")
        self.speed = speed

    def start_replay(self, wall: float, t_first: float) -> None:
        """A recording just opened: play it from its start."""
        self._hold(t_first, wall, "playing")
