"""Robot models: URDF → Pinocchio with a free-flyer root, mass properties, collision shapes."""

from ._loader import MODELS_DIR, Robot, RobotModelError, load_fixed, load_robot, resolve_urdf

__all__ = ["MODELS_DIR", "Robot", "RobotModelError", "load_fixed", "load_robot", "resolve_urdf"]
