"""How much work one mission may ask for: a spec from the network is not allowed to keep a
service busy for hours or fill its memory. Set with environment variables; the errors say
which field and which limit."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from services.messages import MissionError, MissionSpec, Plan
from services.messages.segments import planned_duration
from services.settings import DEFAULTS, Settings


@dataclass(frozen=True)
class Limits:
    max_steps: int = DEFAULTS.MAX_STEPS  # control steps of one mission (85 s at 1 kHz is 85 000)
    max_states: int = DEFAULTS.MAX_STATES  # states it publishes

    @classmethod
    def from_env(cls, env: Mapping[str, str] | None = None) -> Limits:
        """FLYALONG_MAX_STEPS and FLYALONG_MAX_STATES (a bad one: a ValueError naming it)."""
        return cls.of(Settings.from_env(env))

    @classmethod
    def of(cls, settings: Settings) -> Limits:
        return cls(settings.MAX_STEPS, settings.MAX_STATES)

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
