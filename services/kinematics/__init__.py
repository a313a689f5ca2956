"""The kinematics: flying a Plan through the free-floating simulation, resolved-rate control,
and deciding the mission's outcome."""

from .control import dls_solve
from .flight import fly, outcome_event, running_event
from .outcome import decide, exit_code, unchecked
from .simulation import Simulation

__all__ = ["Simulation", "decide", "dls_solve", "exit_code", "fly", "outcome_event",
           "running_event", "unchecked"]
