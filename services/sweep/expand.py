"""A SweepSpec into its runs: the base mission, its dispersions applied, one concrete
MissionSpec and seed per run. Pure and deterministic: the same sweep, base and seed give the
same runs (their ids aside, which carry the sweep id)."""

from __future__ import annotations

import copy
import math
import secrets

import numpy as np
from pydantic import ValidationError

from services.messages import (
    Dispersion,
    MissionError,
    MissionSpec,
    SweepRun,
    SweepSpec,
    format_validation_error,
    merge_overrides,
)

from .paths import PathError, locate, numeric


class SweepError(MissionError):
    """A sweep that cannot be run; the message names the field (and the run) at fault."""

    reason = "invalid"


def new_sweep_id(stem: str) -> str:
    return f"{stem}-{secrets.token_hex(4)}"


def run_mission_id(sweep_id: str, index: int, runs: int) -> str:
    return f"{sweep_id}-{index:0{max(3, len(str(runs - 1)))}d}"


def apply_overrides(sweep: SweepSpec, base: dict) -> MissionSpec:
    """The base mission with the sweep's overrides, validated (errors say `mission.<field>`)."""
    doc = merge_overrides(base, sweep.overrides)
    doc.setdefault("id", sweep.id)
    try:
        return MissionSpec.model_validate(doc)
    except ValidationError as err:
        raise SweepError("mission: " + "; ".join(format_validation_error(err))) from None


def check_paths(sweep: SweepSpec, base: dict) -> None:
    """Every dispersion names a numeric field of the base mission, each at most once."""
    seen: dict[str, int] = {}
    for i, d in enumerate(sweep.dispersions):
        where = f"dispersions[{i}].path"
        try:
            found = locate(base, d.path)
        except PathError as err:
            raise SweepError(f"{where}: {d.path}: {err}") from None
        if not numeric(found.value):
            kind = "absent (null)" if found.value is None else f"a {type(found.value).__name__}"
            raise SweepError(f"{where}: {d.path} is {kind} in the base mission, not a number")
        key = f"{id(found.container)}:{found.key}"
        if key in seen:
            raise SweepError(f"{where}: {d.path} is dispersed already by dispersions[{seen[key]}]")
        seen[key] = i


def run_seeds(seed: int, runs: int) -> list[int]:
    """Each run's own seed, from the master seed (numpy's SeedSequence: independent streams)."""
    children = np.random.SeedSequence(seed).spawn(runs)
    return [int(c.generate_state(1, np.uint64)[0] >> np.uint64(1)) for c in children]


def grid_cell(sweep: SweepSpec, index: int) -> dict[int, float]:
    """The grid values of run `index` (dispersion number -> value): the runs go through the
    product of the grids in turn (the first grid varies slowest), and round again."""
    grids = [(i, d.values or []) for i, d in enumerate(sweep.dispersions) if d.distribution == "grid"]
    k = index % max(1, math.prod(len(v) for _, v in grids))
    out: dict[int, float] = {}
    for i, values in reversed(grids):
        k, r = divmod(k, len(values))
        out[i] = values[r]
    return out


def draw(d: Dispersion, rng: np.random.Generator, grid_value: float | None) -> float:
    if d.distribution == "uniform":
        return float(rng.uniform(d.low, d.high))
    if d.distribution == "normal":
        return float(rng.normal(d.mean, d.std))
    assert grid_value is not None
    return float(grid_value)


def expand(sweep: SweepSpec, base: dict, sweep_id: str) -> list[SweepRun]:
    """The sweep's runs, pending, each with its concrete spec. Raises SweepError naming the
    field: a path that is not a numeric field of the mission, or a run whose values make
    a mission that is not valid (`run 7 (initial.joints_deg[1] = ...): ...`)."""
    spec = apply_overrides(sweep, base)
    doc = spec.model_dump(exclude_none=True)
    check_paths(sweep, doc)
    n = sweep.run_count()
    runs = []
    for index, seed in enumerate(run_seeds(sweep.seed, n)):
        rng = np.random.default_rng(seed)
        grid = grid_cell(sweep, index)
        run_doc = copy.deepcopy(doc)
        mission_id = run_mission_id(sweep_id, index, n)
        run_doc["id"] = mission_id
        values: dict[str, float] = {}
        for i, d in enumerate(sweep.dispersions):
            found = locate(run_doc, d.path)
            x = draw(d, rng, grid.get(i))
            value = float(found.value) + x if d.offset() else x  # type: ignore[arg-type]
            found.container[found.key] = value  # type: ignore[index]
            values[d.path] = value
        try:
            run_spec = MissionSpec.model_validate(run_doc)
        except ValidationError as err:
            shown = ", ".join(f"{p} = {v:.6g}" for p, v in values.items())
            raise SweepError(f"run {index} ({shown}): "
                             + "; ".join(format_validation_error(err))) from None
        runs.append(SweepRun(sweep_id=sweep_id, index=index, mission_id=mission_id, seed=seed,
                             values=values, spec=run_spec))
    return runs
