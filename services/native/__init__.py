"""The compiled parts (native/*.cpp, built by `make install` through native/build.py).

`MissionLoop` is the kinematics core's mission loop in C++ against Pinocchio's C++ API
(services.kinematics.simulation runs it; its Python loop stays as the oracle); `PairSweep`
the collision check's broad phase (services.collision.sweep; the exhaustive check is its
oracle); `repr_float_rows` and `CsvRow` the text log's rows (services.recorder.textlog; its
Python path is the oracle); `FrameTf` a recording's /tf (services.recorder.foxglove.FrameTree;
its Python path is the oracle); `state_rows` and `clearance_rows` the viewer's numbers of a
block of the stream (services.viewer.rows; pydantic's decode is the oracle). The extension
shares Pinocchio's objects with its Python bindings: a `pin.Model` passed in is the C++ model
itself (Boost.Python), so pinocchio is imported first.

`available()` says whether the extension is built; `FLYALONG_CORE=python` makes every mission
run the Python loop and the exhaustive check instead (to compare, or where the build is
missing).
"""

from __future__ import annotations

import os

import pinocchio  # noqa: F401  (registers the converters the extension's arguments go through)

try:
    from ._native import (
        CsvRow,
        FrameTf,
        MissionLoop,
        PairSweep,
        clearance_rows,
        repr_float_rows,
        state_rows,
    )
except ImportError as exc:  # not built: `make install` builds it
    CsvRow = FrameTf = MissionLoop = PairSweep = repr_float_rows = None  # type: ignore[assignment,misc]
    state_rows = clearance_rows = None  # type: ignore[assignment]
    _MISSING = f"the compiled core is not built ({exc}); run `make install`"
else:
    _MISSING = ""


def available() -> bool:
    """Whether the compiled core can be used (built, and not turned off by FLYALONG_CORE)."""
    return _MISSING == "" and os.environ.get("FLYALONG_CORE", "native") != "python"


def missing() -> str:
    """Why the compiled core is not used ('' when it is)."""
    if os.environ.get("FLYALONG_CORE", "native") == "python":
        return "FLYALONG_CORE=python"
    return _MISSING


__all__ = ["CsvRow", "FrameTf", "MissionLoop", "PairSweep", "available", "clearance_rows", "missing",
           "repr_float_rows", "state_rows"]
