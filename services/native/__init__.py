"""The compiled parts (native/*.cpp, built by `make install` through native/build.py).

Each one does in C++ what a Python path does too, and that Python path is its oracle: the
tests compare the two, and the Python path runs where the extension is missing.

- `MissionLoop`: the kinematics core's mission loop, against Pinocchio's C++ API
  (services.kinematics.simulation; oracle: its Python loop). `MissionLoop(model, config)`
  reads the dict of `Simulation._native_config` once, into typed C++: a key missing or of the
  wrong type is a KeyError or TypeError naming it (`parts[1].angle`). `MissionLoop.state_line`
  writes a state's bytes as the serializer does (oracle: `encode`).
- `PairSweep`: the collision check's broad phase (services.collision.sweep; oracle: the
  exhaustive check).
- `clearance_line`: a Clearance's bytes from the check's numbers (services.collision.checker;
  oracle: pydantic's serializer).
- `state_numbers` and `clearance_numbers`: a block of the stream read as numbers (the viewer's
  rows, the collision service's configurations; oracle: pydantic's decode).
- `repr_float_rows` and `CsvRow`: the text log's rows (services.recorder.textlog; oracle: its
  Python path).
- `FrameTf`: a recording's /tf (services.recorder.foxglove.FrameTree; oracle: its Python
  path).
- `ChunkRecords`: an MCAP chunk's records as a recording writes them
  (services.recorder.mcap_writer.CompiledWriter; oracles: LeanWriter and mcap's own writer).

The extension shares Pinocchio's objects with its Python bindings: a `pin.Model` passed in is
the C++ model itself (Boost.Python), so pinocchio is imported first.

`available()` says whether the extension is built and in use; `FLYALONG_CORE=python` makes
every mission run the Python paths instead (to compare them, or where the build is missing).
Why each part is compiled, with its figures: docs/decisions/ (0006, 0011, 0017, 0019, 0021,
0026, 0028, 0034).
"""

from __future__ import annotations

import numpy as np
import pinocchio  # noqa: F401  (registers the converters the extension's arguments go through)

from services.settings import one

try:
    from ._native import (
        ChunkRecords,
        CsvRow,
        FrameTf,
        MissionLoop,
        PairSweep,
        clearance_line,
        clearance_rows,
        repr_float_rows,
        state_rows,
    )
except ImportError as exc:  # not built: `make install` builds it
    CsvRow = FrameTf = MissionLoop = PairSweep = repr_float_rows = ChunkRecords = None  # type: ignore[assignment,misc]
    state_rows = clearance_rows = clearance_line = None  # type: ignore[assignment]
    _MISSING = f"the compiled core is not built ({exc}); run `make install`"
else:
    _MISSING = ""


def available() -> bool:
    """Whether the compiled core can be used (built, and not turned off by FLYALONG_CORE)."""
    return _MISSING == "" and one("CORE") != "python"


# The columns of state_numbers: seq, t, base position (3), base quaternion (4), probe position
# (3), system CoM (3), err_pos, err_rot, sigma_min, then q. Of clearance_numbers: seq, t,
# min_distance, in_collision, below_margin, the closest pair's point_a (3) and point_b (3).
S_SEQ, S_T, S_BASE, S_BASE_Q, S_EE, S_COM, S_ERR_POS, S_ERR_ROT, S_SIGMA, S_Q = (
    0, 1, slice(2, 5), slice(5, 9), slice(9, 12), slice(12, 15), 15, 16, 17, 18)
C_SEQ, C_T = 0, 1


def _packed(got: tuple[bytes, int]) -> np.ndarray:
    data, columns = got
    return np.frombuffer(data, dtype=np.float64).reshape(-1, columns)


def state_numbers(payload: bytes, mission_id: str) -> np.ndarray | None:
    """A block of RobotState lines of `mission_id` as rows of numbers (the S_ columns), read
    without pydantic (native/stream_rows.cpp), or None: a line not laid out as the serializer
    writes a valid state of that mission, or the compiled core not used. Then decode each line:
    a block read here is one pydantic takes, with the same values."""
    if not available():
        return None
    got = state_rows(payload, mission_id)
    return None if got is None else _packed(got)


def clearance_numbers(payload: bytes, mission_id: str) -> tuple[np.ndarray, list[tuple[str, str]]] | None:
    """A block of Clearance lines as rows of numbers (the C_ columns) and each one's closest
    pair (a, b), or None (as state_numbers)."""
    if not available():
        return None
    got = clearance_rows(payload, mission_id)
    if got is None:
        return None
    packed, names = got
    return _packed(packed), list(zip(names[0::2], names[1::2], strict=True))


def missing() -> str:
    """Why the compiled core is not used ('' when it is)."""
    if one("CORE") == "python":
        return "FLYALONG_CORE=python"
    return _MISSING


__all__ = ["CsvRow", "FrameTf", "MissionLoop", "PairSweep", "available", "clearance_line",
           "clearance_numbers", "missing", "repr_float_rows", "state_numbers"]
