"""The clearance check's broad phase, compiled (native/collision.cpp): one C++ call per state
places the shapes, bounds every monitored pair's distance from a capsule around each shape,
and runs coal only on the pairs that can be below the safety clearance or among the closest
few. The exhaustive check (CollisionWorld.distances, every pair) stays as its oracle and as
the check where the extension is not built (or FLYALONG_CORE=python).
"""

from __future__ import annotations

import numpy as np

from services import native

from .world import CollisionWorld

# One of the nearest pairs: (pair index, signed distance, witness point on a, on b).
Near = tuple[int, float, list[float], list[float]]


def available() -> bool:
    """Whether the broad phase can run (the extension built, and not turned off)."""
    return native.available()


class Sweep:
    """The broad phase of one collision world. It computes into the world's own Pinocchio
    workspace (its placements and distance results), so it is no more thread-safe than the
    world."""

    def __init__(self, world: CollisionWorld, margin: float, closest: int) -> None:
        if native.PairSweep is None:
            raise RuntimeError(f"collision broad phase: {native.missing() or 'not built'}")
        self._native = native.PairSweep(world.robot.model, world.geometry, world.workspace,
                                        float(margin), int(closest))
        self.exact = 0  # pairs given an exact distance, over every check (the rest were bounded)
        self.checks = 0

    def check(self, q: np.ndarray) -> tuple[np.ndarray, list[Near]]:
        """(distances, nearest): every pair's distance at q, exact wherever it can be below
        the margin or among the closest (elsewhere a lower bound above both), and the closest
        pairs nearest first (ties: lower pair index first), as the exhaustive check gives."""
        d, nearest, exact = self._native.check(q)
        self.exact += exact
        self.checks += 1
        return d, nearest

    def last_bounds(self) -> np.ndarray:
        """The lower bounds of every pair's distance at the last check."""
        return self._native.last_bounds()
