"""Poses and small vector types shared by every message.

Quaternions are (x, y, z, w) everywhere on the wire. RPY angles are roll, pitch, yaw about
fixed x, y, z axes, composed R = Rz(yaw) Ry(pitch) Rx(roll) (URDF's and Pinocchio's
`rpy.rpyToMatrix` convention). The conversions themselves live in services.geometry.
"""

from __future__ import annotations

import math
from typing import Annotated

import numpy as np
from pydantic import AfterValidator, BaseModel, ConfigDict, Field, model_validator

from services.geometry import matrix_to_quaternion, quaternion_to_matrix, rpy_to_matrix

FiniteFloat = Annotated[float, Field(allow_inf_nan=False)]
Vec3 = Annotated[list[FiniteFloat], Field(min_length=3, max_length=3)]


def _unit_quaternion(q: list[float]) -> list[float]:
    n = math.sqrt(sum(x * x for x in q))
    if abs(n - 1.0) > 1e-6:
        raise ValueError(f"quaternion must have unit norm (x, y, z, w), got norm {n:.6g}")
    return q


Quat = Annotated[
    list[FiniteFloat], Field(min_length=4, max_length=4), AfterValidator(_unit_quaternion)
]
Matrix3 = Annotated[list[Vec3], Field(min_length=3, max_length=3)]


class Frozen(BaseModel):
    """Base of every message: immutable, unknown fields are an error (typos get caught)."""

    # inf is a legal value in places (realtime_factor): JSON has no literal for it, so it
    # travels as the string "Infinity", which every field reads back as a float.
    model_config = ConfigDict(frozen=True, extra="forbid", ser_json_inf_nan="strings")


class Pose(Frozen):
    """A rigid pose on the wire: position (m) and unit quaternion (x, y, z, w)."""

    position: Vec3
    quaternion: Quat = [0.0, 0.0, 0.0, 1.0]


class PoseInput(Frozen):
    """A pose as a user writes it: a position and at most one way of giving the orientation.

    `rpy` in radians, `rpy_deg` in degrees, `quaternion` as (x, y, z, w), or `rotation` as a
    3x3 matrix (rows), as in the paper's eq. (13). No orientation means identity.
    """

    position: Vec3
    rpy: Vec3 | None = None
    rpy_deg: Vec3 | None = None
    quaternion: Quat | None = None
    rotation: Matrix3 | None = None

    @model_validator(mode="after")
    def _one_orientation(self) -> PoseInput:
        given = [k for k in ("rpy", "rpy_deg", "quaternion", "rotation") if getattr(self, k)]
        if len(given) > 1:
            raise ValueError(f"give the orientation one way only, got {', '.join(given)}")
        if self.rotation is not None:
            r = np.asarray(self.rotation, float)
            if np.abs(r @ r.T - np.eye(3)).max() > 1e-6 or np.linalg.det(r) < 0:
                raise ValueError("rotation must be a proper orthonormal 3x3 matrix")
        return self

    def matrix(self) -> np.ndarray:
        if self.rotation is not None:
            return np.asarray(self.rotation, float)
        if self.quaternion is not None:
            return quaternion_to_matrix(self.quaternion)
        if self.rpy is not None:
            return rpy_to_matrix(self.rpy)
        if self.rpy_deg is not None:
            return rpy_to_matrix([math.radians(a) for a in self.rpy_deg])
        return np.eye(3)

    def to_pose(self) -> Pose:
        return Pose(position=list(self.position), quaternion=matrix_to_quaternion(self.matrix()))
