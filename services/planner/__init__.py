"""Trajectory planning: the paper's circle (eq. 11-13), lines, joint paths, approach, hold, stow."""

from services.messages.segments.profiles import angle_profile, quintic, quintic_in_time, trapezoid_angle

from .plan import (
    PlanningError,
    accepted_event,
    build_plan,
    failed_event,
    plan_mission,
    planned_event,
)
from .reference import CompiledPlan, Reference

__all__ = [
    "CompiledPlan", "PlanningError", "Reference", "accepted_event", "angle_profile", "build_plan",
    "failed_event", "plan_mission", "planned_event", "quintic",
    "quintic_in_time", "trapezoid_angle",
]
