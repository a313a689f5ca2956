"""Collision checking: signed clearance of every monitored body pair (self, carrier, target)
per RobotState, and the mission's verdict (docs/collision.md).

`checker_for(spec, robot)` is what the in-process pipeline and the collision service use.
"""

from __future__ import annotations

from services.messages import MissionFileError, MissionSpec
from services.robot import Robot, RobotModelError

from .checker import CLOSEST, ClearanceChecker
from .exclusions import Exclusion, ExclusionFileError, exclusion_file, read_exclusions
from .verdict import Crossing, VerdictTracker, first_crossing
from .world import CollisionSetupError, CollisionWorld, Pair, Shape


class MissionCollisionError(CollisionSetupError, MissionFileError, RobotModelError):
    """A mission whose collision world cannot be built (a target that does not load, a bad
    exclusion file). It is a MissionFileError too, so `flyalong simulate` prints it as a bad
    field of the mission file rather than a traceback."""


def checker_for(spec: MissionSpec, robot: Robot) -> ClearanceChecker | None:
    """The mission's checker; None if the robot has no pair to monitor. Raises
    MissionCollisionError naming the field (`target.model: ...`)."""
    try:
        world = CollisionWorld(robot, spec.target)
    except CollisionSetupError as err:
        raise MissionCollisionError(str(err)) from None
    if world.n_pairs == 0:
        return None
    return ClearanceChecker(world, spec.id, spec.safety_clearance)


__all__ = [
    "CLOSEST", "ClearanceChecker", "CollisionSetupError", "CollisionWorld", "Crossing", "Exclusion",
    "ExclusionFileError", "MissionCollisionError", "Pair", "Shape", "VerdictTracker", "checker_for",
    "exclusion_file", "first_crossing", "read_exclusions",
]
