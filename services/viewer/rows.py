"""A block of the stream as the viewer's rows of numbers, read by the compiled reader
(native/stream_rows.cpp) without a pydantic model per line.

The reader takes a block only when every line of it is laid out as the serializer writes a
valid message of the mission (the fields in order, numbers as JSON numbers, all finite, a
unit quaternion): what it reads is then what pydantic reads, value for value. Anything else,
and wherever the extension is not built or FLYALONG_CORE=python, gives None: the viewer then
decodes the block line by line with pydantic (the oracle), which says what is wrong with it.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from pydantic import TypeAdapter, ValidationError

from services import native
from services.geometry import rotate_rows
from services.messages._mission import MissionId

from .mission import (
    BASE,
    BASE_COM,
    BASE_Q,
    C_PAIR,
    CLEARANCE_COLUMNS,
    COM,
    EE,
    ERR_POS,
    ERR_ROT,
    SEQ,
    SIGMA,
    Q,
    T,
)

# The reader's columns (native/stream_rows.cpp): a state's seq, t, base position, base
# quaternion, probe position, system CoM, err_pos, err_rot, sigma_min, then q; a clearance's
# seq, t, min_distance, in_collision, below_margin, point_a, point_b of the closest pair.
_S_SEQ, _S_T, _S_BASE, _S_BASE_Q, _S_EE, _S_COM, _S_ERR_POS, _S_ERR_ROT, _S_SIGMA, _S_Q = (
    0, 1, slice(2, 5), slice(5, 9), slice(9, 12), slice(12, 15), 15, 16, 17, 18)
_C_SEQ = 0

_MISSION_ID = TypeAdapter(MissionId)


@lru_cache(maxsize=256)
def _valid_id(mission_id: str) -> bool:
    """Whether a message may carry this mission id (a key's id may be longer than a MissionId)."""
    try:
        _MISSION_ID.validate_python(mission_id)
    except ValidationError:
        return False
    return True


def _packed(got: tuple[bytes, int]) -> np.ndarray:
    data, columns = got
    return np.frombuffer(data, dtype=np.float64).reshape(-1, columns)


def state_rows(payload: bytes, mission_id: str, base_lever: tuple[float, float, float]) -> np.ndarray | None:
    """The block's states in the layout of services.viewer.mission's state rows (the carrier's
    CoM from the base pose and `base_lever`, as MissionView.on_state computes it), or None."""
    if not native.available() or not _valid_id(mission_id):
        return None
    got = native.state_rows(payload, mission_id)
    if got is None:
        return None
    a = _packed(got)
    rows = np.empty((len(a), Q + a.shape[1] - _S_Q))
    rows[:, T] = a[:, _S_T]
    rows[:, BASE] = a[:, _S_BASE]
    rows[:, BASE_Q] = a[:, _S_BASE_Q]
    rows[:, EE] = a[:, _S_EE]
    rows[:, COM] = a[:, _S_COM]
    rows[:, BASE_COM] = rows[:, BASE] + rotate_rows(rows[:, BASE_Q], base_lever)
    rows[:, ERR_POS], rows[:, ERR_ROT], rows[:, SIGMA] = a[:, _S_ERR_POS], a[:, _S_ERR_ROT], a[:, _S_SIGMA]
    rows[:, SEQ] = a[:, _S_SEQ]
    rows[:, Q:] = a[:, _S_Q:]
    return rows


def clearance_rows(payload: bytes, mission_id: str) -> tuple[np.ndarray, list[tuple[str, str]]] | None:
    """The block's clearances in the layout of the viewer's clearance rows (the pair column left
    for the mission to number) and each one's closest pair (a, b), or None."""
    if not native.available() or not _valid_id(mission_id):
        return None
    got = native.clearance_rows(payload, mission_id)
    if got is None:
        return None
    packed, names = got
    a = _packed(packed)
    rows = np.empty((len(a), CLEARANCE_COLUMNS))
    rows[:, :C_PAIR] = a[:, _C_SEQ + 1:]
    return rows, list(zip(names[0::2], names[1::2], strict=True))
