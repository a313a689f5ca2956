"""The paper's local text storage: one CSV row per state, the file opened for append at every
write and created again (with its header) if it was deleted meanwhile.

Columns (fixed, documented in docs/messages.md): t, base_x, base_y, base_z, base_qx, base_qy,
base_qz, base_qw, q1 … qn, dq1 … dqn, ee_x, ee_y, ee_z, ee_qx, ee_qy, ee_qz, ee_qw, err_pos,
err_rot, com_x, com_y, com_z, then sigma_min, rate_limited, segment, seq.
"""

from __future__ import annotations

import os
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


class TextLog:
    """Buffered rows, written by opening the file in append mode for each batch."""

    def __init__(self, path: str | Path, joints: int, batch: int = 100) -> None:
        self.path = Path(path)
        self.joints = joints
        self.batch = batch
        self.rows: list[str] = []
        self.written = 0
        self.recreated = 0

    def add(self, state: RobotState) -> None:
        self.rows.append(",".join(csv_row(state)))
        if len(self.rows) >= self.batch:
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
