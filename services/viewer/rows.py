"""A block of the stream as the viewer's rows of numbers, read by the compiled reader
(services.native.state_numbers) without a pydantic model per line.

The reader takes a block only when every line of it is laid out as the serializer writes a
valid message of the mission: what it reads is then what pydantic reads, value for value.
Anything else, and wherever the compiled core is not used, gives None: the viewer then decodes
the block line by line with pydantic (the oracle), which says what is wrong with it.
"""

from __future__ import annotations

import numpy as np

from services import native
from services.geometry import rotate_rows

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


def state_rows(payload: bytes, mission_id: str, base_lever: tuple[float, float, float]) -> np.ndarray | None:
    """The block's states in the layout of services.viewer.mission's state rows (the carrier's
    CoM from the base pose and `base_lever`, as MissionView.on_state computes it), or None."""
    a = native.state_numbers(payload, mission_id)
    if a is None:
        return None
    rows = np.empty((len(a), Q + a.shape[1] - native.S_Q))
    rows[:, T] = a[:, native.S_T]
    rows[:, BASE] = a[:, native.S_BASE]
    rows[:, BASE_Q] = a[:, native.S_BASE_Q]
    rows[:, EE] = a[:, native.S_EE]
    rows[:, COM] = a[:, native.S_COM]
    rows[:, BASE_COM] = rows[:, BASE] + rotate_rows(rows[:, BASE_Q], base_lever)
    rows[:, ERR_POS] = a[:, native.S_ERR_POS]
    rows[:, ERR_ROT] = a[:, native.S_ERR_ROT]
    rows[:, SIGMA] = a[:, native.S_SIGMA]
    rows[:, SEQ] = a[:, native.S_SEQ]
    rows[:, Q:] = a[:, native.S_Q:]
    return rows


def clearance_rows(payload: bytes, mission_id: str) -> tuple[np.ndarray, list[tuple[str, str]]] | None:
    """The block's clearances in the layout of the viewer's clearance rows (the pair column left
    for the mission to number) and each one's closest pair (a, b), or None."""
    got = native.clearance_numbers(payload, mission_id)
    if got is None:
        return None
    a, pairs = got
    rows = np.empty((len(a), CLEARANCE_COLUMNS))
    rows[:, :C_PAIR] = a[:, native.C_T:]
    return rows, pairs
