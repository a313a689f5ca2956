"""The in-process pipeline: the same cores as the services, one process, no bus."""

from .pipeline import MissionResult, describe, failed_summary, prepare, run_mission, simulate_to
from .trace import Trace

__all__ = ["MissionResult", "Trace", "describe", "failed_summary", "prepare", "run_mission",
           "simulate_to"]
