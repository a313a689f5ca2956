"""Free-floating kinematics: generalized Jacobian from zero momentum, resolved-rate control."""

from .control import dls_solve
from .floating import Evaluation, FreeFloating, integrate_joint_path, magnus4
from .simulation import Simulation

__all__ = [
    "Evaluation", "FreeFloating", "Simulation", "dls_solve", "integrate_joint_path", "magnus4",
]
