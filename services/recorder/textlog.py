"""The paper's local text storage: one CSV row per state, the file opened for append at every
write and created again (with its header) if it was deleted meanwhile.

Columns (fixed, documented in docs/messages.md): t, base_x, base_y, base_z, base_qx, base_qy,
base_qz, base_qw, q1 … qn, dq1 … dqn, ee_x, ee_y, ee_z, ee_qx, ee_qy, ee_qz, ee_qw, err_pos,
err_rot, com_x, com_y, com_z, then sigma_min, rate_limited, segment, seq.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from pathlib import Path

from services.messages import RobotState

EXTRA = ("sigma_min", "rate_limited", "segment", "seq")


def csv_header(n: int) -> list[str]:
    return [
        "t", "base_x", "base_y", "base_z", "base_qx", "base_qy", "base_qz", "base_qw",
        *(f"q{i}" for i in range(1, n + 1)), *(f"dq{i}" for i in range(1, n + 1)),
        "ee_x", "ee_y", "ee_z", "ee_qx", "ee_qy", "ee_qz", "ee_qw", "err_pos", "err_rot",
        "com_x", "com_y", "com_z", *EXTRA,
    ]


def csv_row(s: RobotState) -> list[str]:
    # repr() of a float round-trips exactly: the text log holds the very same numbers.
    nums = [s.t, *s.base.position, *s.base.quaternion, *s.q, *s.dq, *s.ee.position,
            *s.ee.quaternion, s.err_pos, s.err_rot, *s.com, s.sigma_min]
    return [repr(float(v)) for v in nums] + [str(int(s.rate_limited)), s.segment, str(s.seq)]


def csv_row_json(s: dict) -> list[str]:
    """`csv_row` of a RobotState already parsed from its JSON payload (the recorder's fast path:
    no model validation per state). The same strings, field for field."""
    base, ee = s["base"], s["ee"]
    nums = [s["t"], *base["position"], *base["quaternion"], *s["q"], *s["dq"], *ee["position"],
            *ee["quaternion"], s["err_pos"], s["err_rot"], *s["com"], s["sigma_min"]]
    return [repr(float(v)) for v in nums] + [str(int(s.get("rate_limited", False))),
                                             s.get("segment", ""), str(s["seq"])]


class TextLog:
    """Buffered rows, written by opening the file in append mode for each batch.

    A batch is written when it holds `batch` rows or its oldest row is `max_delay` seconds old
    (a slow mission, or a crash, then loses at most that much of the log); `flush_if_due` does
    the same from a caller's timer when no rows arrive. `clock` (seconds, monotonic) is what
    the delay is measured on: a test's own clock, or the recording's."""

    def __init__(self, path: str | Path, joints: int, batch: int = 100,
                 max_delay: float | None = 1.0,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.path = Path(path)
        self.joints = joints
        self.batch = batch
        self.max_delay = max_delay
        self.clock = clock
        self.rows: list[str] = []
        self.written = 0
        self.recreated = 0
        self._oldest = 0.0  # clock time of the first buffered row

    def add(self, state: RobotState) -> None:
        self.add_row(csv_row(state))

    def add_row(self, row: list[str]) -> None:
        if not self.rows:
            self._oldest = self.clock()
        self.rows.append(",".join(row))
        if len(self.rows) >= self.batch:
            self.flush()
        elif self.max_delay is not None and self.clock() - self._oldest >= self.max_delay:
            self.flush()

    def flush_if_due(self, now: float | None = None) -> None:
        now = self.clock() if now is None else now
        if self.rows and self.max_delay is not None and now - self._oldest >= self.max_delay:
            self.flush()

    def flush(self) -> None:
        if not self.rows:
            return
        self.path.parent.mkdir(parents=True, exist_ok=True)
        existed = self.path.exists()
        if not existed and self.written:
            self.recreated += 1
        with open(self.path, "a", encoding="utf-8") as f:
            if not existed or os.path.getsize(self.path) == 0:
                f.write(",".join(csv_header(self.joints)) + "\n")
            f.write("\n".join(self.rows) + "\n")
        self.written += len(self.rows)
        self.rows.clear()
