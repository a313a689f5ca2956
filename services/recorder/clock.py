"""Log times of a recording, and what a mission's messages say about how it ended.

Log time (nanoseconds since the Unix epoch), per message:

- `state`, `clearance`, `coverage`: the mission's start + the message's own `t` (simulated seconds). The
  start is the wall time of the mission's `running` event; before that event is seen (a
  recorder started mid-mission), the receipt time of the first timed message minus its `t`.
- `events`: the event's own `wall_time`.
- `spec`, `plan`, `summary`, `verdict` (no timestamp of their own): the receipt time.
- never earlier than the message before it in the file: log times never decrease, so reading
  a recording in log-time order gives the order it was received in, whatever the clocks do
  (a mission flown faster than real time has states "ahead" of the wall clock; its end event
  then takes the last state's time).

Publish time is always the receipt time (wall clock) at the recorder.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from services.messages import TERMINAL

TIMED = ("state", "clearance", "coverage")
MAX_NS = 2**63  # MCAP's log times are unsigned 64-bit nanoseconds; this leaves room to add


@dataclass
class LogClock:
    start_ns: int | None = None
    last_ns: int = 0

    def __call__(self, topic: str, message: dict | None, received_ns: int) -> int:
        natural = received_ns
        if message is not None:
            try:
                if topic in TIMED:
                    t_ns = round(float(message["t"]) * 1e9)
                    if self.start_ns is None:
                        self.start_ns = received_ns - t_ns
                    natural = self.start_ns + t_ns
                elif topic == "events":
                    natural = round(float(message["wall_time"]) * 1e9)
                    if message.get("kind") == "running" and self.start_ns is None:
                        self.start_ns = natural - round(float(message.get("sim_time") or 0.0) * 1e9)
            except (KeyError, TypeError, ValueError, OverflowError):
                natural = received_ns  # not the message it claims to be: recorded as received
        if not 0 <= natural < MAX_NS:  # a time MCAP cannot hold (a bad payload): the receipt's
            natural = received_ns
        if self.start_ns is not None and not -MAX_NS < self.start_ns < MAX_NS:
            self.start_ns = None
        self.last_ns = max(natural, self.last_ns)
        return self.last_ns


@dataclass
class Outcome:
    """How a mission ended, from its messages: the first terminal event's status and verdict
    (the outcome, decided once by the service that ended it), else the summary's."""

    status: str = ""  # completed / failed / cancelled / "" (not ended)
    verdict: str = ""  # the collision verdict: safe / clearance-violated / collision / unchecked
    reason: str = ""
    detail: str = ""
    terminal: bool = False
    summary: bool = False
    counts: dict[str, int] = field(default_factory=dict)
    first_state_t: float | None = None  # > 0: the file misses the mission's first states
    last_state_t: float | None = None  # the latest state's (where a recording that failed stopped)

    @property
    def gap(self) -> str:
        """What the file misses of the mission's state stream ("" if nothing known)."""
        if self.first_state_t is not None and self.first_state_t > 0.0:
            return f"no states before t={self.first_state_t:.3f} s"
        return ""

    @property
    def collision(self) -> bool:
        """The collision check's finding has come (on its own topic, or in the summary)."""
        return bool(self.counts.get("verdict") or self.summary)

    def see(self, topic: str, message: dict | None) -> None:
        self.counts[topic] = self.counts.get(topic, 0) + 1
        if message is None:
            return
        if topic == "state":
            t = message.get("t")
            if isinstance(t, float | int) and not isinstance(t, bool) and math.isfinite(t):
                self.last_state_t = float(t)
                if self.first_state_t is None:
                    self.first_state_t = float(t)
        elif topic == "events" and message.get("kind") in TERMINAL:
            if not self.terminal:
                self.status = str(message["kind"])
                self.reason = str(message.get("reason") or "")
                self.detail = str(message.get("detail") or "")
                self.verdict = str(message.get("verdict") or self.verdict)
            self.terminal = True
        elif topic == "summary" and "status" in message:
            self.summary = True
            if not self.terminal:
                self.status = str(message["status"])
                self.verdict = str(message.get("verdict") or "")
                failure = message.get("failure")
                failure = failure if isinstance(failure, dict) else {}  # a bad payload: none
                self.reason = str(failure.get("reason") or "")
                self.detail = str(failure.get("detail") or "")
        elif topic == "verdict" and "verdict" in message and not self.verdict:
            self.verdict = str(message["verdict"])

    def metadata(self) -> dict[str, str]:
        return {"status": self.status or "unfinished", "verdict": self.verdict or "unchecked",
                "reason": self.reason, "detail": self.detail, "gap": self.gap,
                **{f"messages.{k}": str(v) for k, v in sorted(self.counts.items())}}
