"""Robot models: URDF → Pinocchio with a free-flyer root, mass properties, collision shapes."""

from ._loader import (
    MODELS_DIR,
    Robot,
    RobotModelError,
    known_models,
    load_fixed,
    load_robot,
    model_dirs,
    registered_only,
    resolve_urdf,
    uploads_dir,
)
from .upload import UploadError, install_model

__all__ = ["MODELS_DIR", "Robot", "RobotModelError", "known_models", "load_fixed", "load_robot",
           "model_dirs", "registered_only", "resolve_urdf", "uploads_dir", "UploadError", "install_model"]
