"""Parameter sweeps: a base mission, dispersions over its numeric fields, many runs of the
in-process pipeline as Ray tasks, and a report (docs/sweeps.md).

`expand` (pure) turns a SweepSpec into its runs; `task` is what one Ray task does; `executor`
drives Ray (retries, timeouts, progress); `report` sums the runs up.
"""

from .expand import SweepError, apply_overrides, expand, new_sweep_id, run_mission_id

__all__ = ["SweepError", "apply_overrides", "expand", "new_sweep_id", "run_mission_id"]
