"""The in-process pipeline: the same cores as the services, one process, no bus."""

from .pipeline import (
    MissionResult,
    clearance_checker,
    describe,
    describe_verdict,
    failed_summary,
    run_mission,
    simulate_to,
)
from .trace import Trace

__all__ = ["MissionResult", "Trace", "clearance_checker", "describe", "describe_verdict",
           "failed_summary", "run_mission", "simulate_to"]
