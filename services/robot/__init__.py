"""Robot models: URDF → Pinocchio with a free-flyer root, mass properties, collision shapes;
and the one reader of URDF and SRDF text for what Pinocchio does not keep (urdf.py)."""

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
from .urdf import (
    Srdf,
    UrdfError,
    UrdfModel,
    check_robot,
    mesh_references,
    parse_srdf,
    parse_urdf,
    read_srdf,
    read_urdf,
)

__all__ = ["MODELS_DIR", "Robot", "RobotModelError", "known_models", "load_fixed", "load_robot",
           "model_dirs", "registered_only", "resolve_urdf", "uploads_dir", "UploadError", "install_model",
           "Srdf", "UrdfError", "UrdfModel", "check_robot", "mesh_references", "parse_srdf",
           "parse_urdf", "read_srdf", "read_urdf"]
