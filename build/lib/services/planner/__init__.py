"""Trajectory planning: the paper's circle (eq. 11-13), lines, joint paths, approach, hold."""

from .plan import PlanningError, build_plan, initial_base, initial_joints
from .profiles import angle_profile, quintic, quintic_in_time, trapezoid_angle
from .reference import CompiledPlan, Reference

__all__ = [
    "CompiledPlan", "PlanningError", "Reference", "angle_profile", "build_plan", "initial_base",
    "initial_joints", "quintic", "quintic_in_time", "trapezoid_angle",
]
