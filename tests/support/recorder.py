"""The recorder tests' builders: states and a summary as the bus delivers them, written into a
recording, a clock the test moves by hand, an observer collecting what a mission emitted, and
a recording's bus messages and a Foxglove line's points read back."""

from __future__ import annotations

from pathlib import Path

from services.messages import MissionSummary, RobotState, encode
from services.recorder import Recording
from services.recorder.reading import read_all
from services.recorder.schemas import FOXGLOVE_CHANNELS
from tests.support.foxglove_decode import decode

SceneUpdate = FOXGLOVE_CHANNELS["/scene/probe_trace"]


class Collect:
    """An observer beside the recording: what the pipeline emitted, as bytes, in order."""

    def __init__(self) -> None:
        self.messages: list[tuple[str, bytes]] = []

    def __call__(self, topic: str, message) -> None:
        self.messages.append((topic, encode(message)))


def bus_messages(path: Path):
    messages, _ = read_all(path)
    return [m for m in messages if not m.topic.startswith("/")]


def points_of(update) -> list[list[float]]:
    if not hasattr(update, "DESCRIPTOR"):  # a foxglove-sdk message: through its encoding
        update = decode(SceneUpdate, update.encode())
    [entity] = update.entities
    return [[p.x, p.y, p.z] for p in entity.lines[0].points]


def state_json(mission_id: str, seq: int, t: float) -> bytes:
    pose = {"position": [0.1 * seq, 0.2, 0.3], "quaternion": [0.0, 0.0, 0.0, 1.0]}
    return encode(RobotState.model_validate({
        "mission_id": mission_id, "seq": seq, "t": t, "base": pose, "base_twist": [0.0] * 6,
        "q": [0.1] * 6, "dq": [0.0] * 6, "ee": pose, "ee_ref": pose, "err_pos": 1e-9,
        "err_rot": 2e-9, "momentum": [0.0] * 6, "com": [0.0, 0.0, 0.0], "sigma_min": 0.5,
        "segment": "circle"}))


def write_states(rec: Recording, seqs: range, mission_id: str = "m", rate: float = 100.0) -> None:
    """States `seqs` (t = seq / rate) into `rec`, each as the bus delivers it."""
    for i in seqs:
        rec.write("state", state_json(mission_id, i, i / rate))


def summary(mission_id: str) -> MissionSummary:
    from services.simulate import failed_summary

    return failed_summary(mission_id, "internal", "test", 0.05).model_copy(
        update={"status": "completed", "failure": None})


class Clock:
    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now
