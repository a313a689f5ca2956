"""Parameter sweeps: what a user submits (SweepSpec, a sweep file is one of these), each run as
stored and served (SweepRun) and the sweep's report (SweepReport). docs/sweeps.md."""

from __future__ import annotations

import math
from typing import Annotated, Literal

from pydantic import Field, model_validator

from ._geometry import FiniteFloat, Frozen
from ._mission import MissionSpec
from ._stream import MissionSummary, Verdict

# A sweep's stem: the sweep id is `<stem>-<8 hex>` and each run's mission id
# `<sweep id>-<index>`, so that a mission id stays within 63 characters.
SweepStem = Annotated[str, Field(pattern=r"^[a-z0-9][a-z0-9-]{0,39}$")]
SweepId = Annotated[str, Field(pattern=r"^[a-z0-9][a-z0-9-]{0,52}$")]
MAX_RUNS = 10_000
# What a run needs besides completing to pass (SweepSpec.pass_requires).
PassRequirement = Literal["safe", "covered"]
PASS_REQUIREMENTS: tuple[str, ...] = ("safe", "covered")
# Which runs' recordings (MCAP and text log) are written (SweepSpec.record).
RecordRuns = Literal["all", "failed", "none"]


class Dispersion(Frozen):
    """One numeric field of the mission, varied from run to run.

    `path` names the field as error messages do: `initial.joints_deg[1]`,
    `target.pose.position[0]`, `trajectory[1].radius` (or `trajectory[1].circle.radius`),
    `control.gain_position`. `uniform` draws in [low, high], `normal` from N(mean, std),
    `grid` takes each of `values` in turn (several grids combine as their product). With
    `mode: offset` the value is added to the base mission's, with `absolute` it replaces it;
    by default uniform and normal are offsets, a grid absolute.
    """

    path: Annotated[str, Field(min_length=1, max_length=200)]
    distribution: Literal["uniform", "normal", "grid"]
    low: FiniteFloat | None = None
    high: FiniteFloat | None = None
    mean: FiniteFloat = 0.0
    std: Annotated[float, Field(ge=0, allow_inf_nan=False)] | None = None
    values: Annotated[list[FiniteFloat], Field(min_length=1, max_length=MAX_RUNS)] | None = None
    mode: Literal["offset", "absolute"] | None = None

    def offset(self) -> bool:
        return self.mode == "offset" if self.mode is not None else self.distribution != "grid"

    @model_validator(mode="after")
    def _parameters(self) -> Dispersion:
        given = {k for k in ("low", "high", "std", "values") if getattr(self, k) is not None}
        need = {"uniform": {"low", "high"}, "normal": {"std"}, "grid": {"values"}}[self.distribution]
        if given != need:
            raise ValueError(f"a {self.distribution} dispersion takes {', '.join(sorted(need))}"
                             + (f" (not {', '.join(sorted(given - need))})" if given - need else ""))
        if self.distribution == "uniform" and self.low > self.high:  # type: ignore[operator]
            raise ValueError("uniform: low must not exceed high")
        if self.distribution != "normal" and self.mean != 0.0:
            raise ValueError("mean is for a normal dispersion")
        return self


class SweepSpec(Frozen):
    """A sweep file: a base mission, its dispersions, how many runs and the master seed.

    `mission` is the base: a path to a mission file (relative to the sweep file; through the
    API, a preset name) or the mission itself. `overrides` change the base before any
    dispersion (mappings merge key by key, like POST /missions' overrides). Each run is the
    base with every dispersion applied, its values drawn from the run's own seed (derived from
    `seed`): the same file and seed give the same runs. A run passes when its mission
    completed and meets each of `pass_requires`: `safe` (the collision verdict), `covered` (the
    coverage verdict: a mission without a coverage never passes on it; a sweep that does not
    ask for `covered` does not compute the coverage: it reads `unchecked`). `record` says whose
    recordings are written: `all` runs', the `failed` ones' (every run that did not pass: it is
    flown again, recorded; docs/decisions/0047), or `none`; every run's summary and verdict are
    kept whatever it says.
    """

    id: SweepStem
    description: str = ""
    mission: str | dict
    overrides: dict = Field(default_factory=dict)
    dispersions: Annotated[list[Dispersion], Field(max_length=256)] = []
    runs: Annotated[int, Field(ge=1, le=MAX_RUNS)] | None = None  # None: the grid's size
    seed: Annotated[int, Field(ge=0, lt=2**63)] = 0
    retries: Annotated[int, Field(ge=0, le=10)] = 1  # more attempts of a run that could not finish
    timeout: Annotated[float, Field(gt=0, allow_inf_nan=False)] = 600.0  # s of wall time per attempt
    pass_requires: Annotated[list[PassRequirement], Field(min_length=1)] = ["safe"]
    record: RecordRuns = "failed"

    @model_validator(mode="after")
    def _distinct_requirements(self) -> SweepSpec:
        if len(set(self.pass_requires)) != len(self.pass_requires):
            raise ValueError(f"pass_requires: each of {', '.join(PASS_REQUIREMENTS)} at most once")
        return self

    @model_validator(mode="after")
    def _run_count(self) -> SweepSpec:
        if self.runs is None and not any(d.distribution == "grid" for d in self.dispersions):
            raise ValueError("runs: give a run count (only a grid says how many runs it has)")
        if self.grid_size() > MAX_RUNS:
            raise ValueError(f"dispersions: the grids make {self.grid_size()} runs, more than {MAX_RUNS}")
        return self

    def grid_size(self) -> int:
        return math.prod(len(d.values or ()) for d in self.dispersions if d.distribution == "grid")

    def run_count(self) -> int:
        return self.runs if self.runs is not None else self.grid_size()


# pending: stored, not yet sent; running: sent to Ray; error: not executed to its end (timed
# out, crashed, interrupted) after every attempt. The others are the mission's own status.
RunStatus = Literal["pending", "running", "completed", "failed", "cancelled", "error"]
SweepStatus = Literal["pending", "running", "done", "interrupted"]


class SweepRun(Frozen):
    """One run of a sweep: its concrete mission (stored before it is dispatched), the seed its
    values were drawn from, and how it ended."""

    sweep_id: SweepId
    index: Annotated[int, Field(ge=0)]
    mission_id: str  # = spec.id = <sweep id>-<index>
    seed: int
    values: dict[str, float]  # dispersion path -> the value the run's mission has there
    spec: MissionSpec
    status: RunStatus = "pending"
    reason: str | None = None  # the mission's failure reason, or why it was not executed
    verdict: Verdict | None = None
    detail: str = ""
    attempts: int = 0
    passed: bool | None = None  # completed and meeting the sweep's pass_requires (safe)
    drift_deg: float | None = None  # base rotation over the first closed circle
    drift_mm: float | None = None  # base translation over it
    min_clearance: float | None = None  # m, closest approach the collision check saw
    within_spec_percent: float | None = None  # of the coverage region (a mission with one)
    wall_time: float | None = None  # s, of the attempt that finished
    worker: str = ""  # host-pid of the Ray worker that ran it
    recording: str | None = None  # path of its MCAP recording (None: not recorded, SweepSpec.record)
    summary: MissionSummary | None = None


class Histogram(Frozen):
    edges: list[float]
    counts: list[int]


class Spread(Frozen):
    """min, max, mean and standard deviation of a quantity over the runs that have it."""

    n: int
    min: float | None = None
    max: float | None = None
    mean: float | None = None
    std: float | None = None
    histogram: Histogram | None = None


class WorstRun(Frozen):
    index: int
    mission_id: str
    status: RunStatus
    reason: str | None = None
    verdict: Verdict | None = None
    min_clearance: float | None = None
    drift_deg: float | None = None
    within_spec_percent: float | None = None
    values: dict[str, float]


class Threshold(Frozen):
    """From what size of a dispersed vector the runs stop passing: `field` (a residual
    velocity, an offset) dispersed component by component with absolute values; a run's size
    is the Euclidean norm of its components. `passed_up_to`: every run at or below it passed;
    `first_failure`: the smallest size of a run that did not (None: every run passed);
    `passed_above`: runs that passed though larger (the bound depends on the direction)."""

    field: str
    components: list[str]
    runs: int  # executed runs counted
    passed_up_to: float | None = None
    first_failure: float | None = None
    failure_index: int | None = None
    failure_reason: str | None = None  # the failure's reason, or its verdict
    passed_above: int = 0


class SweepReport(Frozen):
    """What a sweep found: pass rate (completed and meeting pass_requires, over every run), the
    spread of the base drift over the circle, of the minimum clearance and of the coverage
    within spec, and the worst runs."""

    sweep_id: SweepId
    runs: int
    executed: int  # runs that ended with a mission outcome (not `error`, not pending)
    passed: int
    pass_rate: float  # passed / runs
    statuses: dict[str, int]
    # failure reasons of the runs that failed (or were not executed): `not-settled`,
    # `wheel-saturated`, `collision`, ...
    reasons: dict[str, int] = {}
    verdicts: dict[str, int]
    drift_deg: Spread
    drift_mm: Spread
    min_clearance: Spread  # m
    within_spec_percent: Spread = Spread(n=0)  # % of the region, over the runs with a coverage
    pass_requires: list[str] = ["safe"]
    record: RecordRuns = "failed"  # the sweep's: whose recordings were written
    recorded: int = 0  # runs with a recording (each run's own `recording` says where)
    worst: list[WorstRun]  # failures first, then the smallest clearances
    thresholds: list[Threshold] = []  # vectors dispersed absolutely: the size runs fail from
    files: list[str] = []  # written beside the recordings (report.json, report.png)
