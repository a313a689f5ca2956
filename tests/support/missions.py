"""Missions made for a test and flights compared: a spec with fields changed, the chaser's elbow
near its joint limit, and two summaries equal but for the wall time."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from services.messages import MissionSpec


def variant(spec: MissionSpec, **changes) -> MissionSpec:
    data = spec.model_dump(exclude_none=True)
    for path, value in changes.items():
        node = data
        keys = path.split("__")
        for k in keys[:-1]:
            node = node[int(k)] if k.isdigit() else node[k]
        node[int(keys[-1]) if keys[-1].isdigit() else keys[-1]] = value
    return MissionSpec.model_validate(data)


def elbow_near_its_limit(chaser, move: list[float]) -> MissionSpec:
    """Joint 3 at -169 deg (limit ±170, elbow almost straight), then a 10 cm line."""
    q0 = np.radians([175, -40, -169.0, 0, 240, 5])
    m, d = chaser.model, chaser.model.createData()
    pin.framesForwardKinematics(m, d, chaser.configuration(pin.SE3.Identity(), q0))
    p = d.oMf[chaser.ee_frame_id]
    return MissionSpec.model_validate({
        "id": "elbow", "initial": {"joints": q0.tolist()},
        "trajectory": [{"type": "line", "duration": 3.0, "to": {
            "position": (p.translation + move).tolist(), "rotation": p.rotation.tolist()}},
            {"type": "hold", "duration": 0.2}],
        "control": {"rate_hz": 500}, "state_rate_hz": 50})


def same(a, b) -> None:
    """Two summaries equal but for the wall time (and the speed figured from it)."""
    skip = {"wall_time", "steps_per_second"}
    assert a.model_dump(exclude=skip) == b.model_dump(exclude=skip)
