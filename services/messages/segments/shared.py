"""Small pieces more than one kind evaluates with."""

from __future__ import annotations

import numpy as np

from services.geometry import quaternion_to_matrix

from .._geometry import Pose


def pose_matrix(pose: Pose) -> tuple[np.ndarray, np.ndarray]:
    return np.array(pose.position, float), quaternion_to_matrix(pose.quaternion)
