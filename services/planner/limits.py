"""How much work one mission may ask for: a spec from the network is not allowed to keep a
service busy for hours or fill its memory. Set with environment variables; the errors say
which field and which limit."""

from __future__ import annotations

import os
from dataclasses import dataclass

from services.messages import MissionError, MissionSpec, Plan
from services.messages.segments import planned_duration


@dataclass(frozen=True)
class Limits:
    max_steps: int = 20_000_000  # control steps of one mission (85 s at 1 kHz is 85 000)
    max_states: int = 2_000_000  # states it publishes

    @classmethod
    def from_env(cls, env: dict[str, str] | None = None) -> Limits:
        env = dict(os.environ) if env is None else env
        try:
            return cls(int(env.get("FLYALONG_MAX_STEPS", cls.max_steps)),
                       int(env.get("FLYALONG_MAX_STATES", cls.max_states)))
        except ValueError as err:
            raise ValueError(f"FLYALONG_MAX_STEPS / FLYALONG_MAX_STATES: not a whole number: {err}") from None

    def check_spec(self, spec: MissionSpec) -> None:
        """Before planning (a joint path is integrated while planning): each segment's bound."""
        self._check(planned_duration(spec.trajectory), spec.control.rate_hz, spec.state_rate_hz)

    def check_plan(self, plan: Plan) -> None:
        self._check(plan.duration, plan.control.rate_hz, plan.state_rate_hz)

    def _check(self, duration: float, rate: float, state_rate: float) -> None:
        steps = duration * rate
        if steps > self.max_steps:
            raise MissionError(f"trajectory: {steps:,.0f} control steps ({duration:.1f} s at "
                               f"control.rate_hz {rate:g}) are more than the limit of "
                               f"{self.max_steps:,} (FLYALONG_MAX_STEPS)")
        states = duration * state_rate
        if states > self.max_states:
            raise MissionError(f"state_rate_hz: {states:,.0f} states ({duration:.1f} s at "
                               f"{state_rate:g} Hz) are more than the limit of {self.max_states:,} "
                               "(FLYALONG_MAX_STATES)")
