"""Log times of a recording, and what a mission's messages say about how it ended.

Log time (nanoseconds since the Unix epoch), per message:

- `state`, `clearance`: the mission's start + the message's own `t` (simulated seconds). The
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

from dataclasses import dataclass, field

TIMED = ("state", "clearance")
TERMINAL = ("completed", "failed")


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
            except (KeyError, TypeError, ValueError):
                natural = received_ns  # not the message it claims to be: recorded as received
        self.last_ns = max(natural, self.last_ns)
        return self.last_ns


@dataclass
class Outcome:
    """How a mission ended, from its messages: the summary's verdict if one came, else the
    first terminal event's."""

    verdict: str = ""  # completed / failed / "" (not ended)
    reason: str = ""
    detail: str = ""
    collision: str = ""  # the CollisionSummary verdict, if any
    terminal: bool = False
    summary: bool = False
    counts: dict[str, int] = field(default_factory=dict)

    def see(self, topic: str, message: dict | None) -> None:
        self.counts[topic] = self.counts.get(topic, 0) + 1
        if message is None:
            return
        if topic == "events" and message.get("kind") in TERMINAL:
            if not self.terminal and not self.summary:
                self.verdict = str(message["kind"])
                self.reason = str(message.get("reason") or "")
                self.detail = str(message.get("detail") or "")
            self.terminal = True
        elif topic == "summary" and "verdict" in message:
            self.summary = True
            self.verdict = str(message["verdict"])
            failure = message.get("failure") or {}
            self.reason = str(failure.get("reason") or "")
            self.detail = str(failure.get("detail") or "")
            collision = message.get("collision") or {}
            self.collision = str(collision.get("verdict") or self.collision)
        elif topic == "verdict" and "verdict" in message:
            self.collision = str(message["verdict"])

    def metadata(self) -> dict[str, str]:
        return {"verdict": self.verdict or "unfinished", "reason": self.reason,
                "detail": self.detail, "collision": self.collision,
                **{f"messages.{k}": str(v) for k, v in sorted(self.counts.items())}}
