"""One mission's clearance check: a RobotState in, a Clearance out; the verdict at the end.

Per state either the broad phase (sweep.py, compiled: exact distances only for the pairs that
can be below the margin or among the closest) or the exhaustive check (every pair; the oracle,
and the check where the extension is not built). Both give the same Clearances and the same
verdict, float for float (tests/test_collision_sweep.py).
"""

from __future__ import annotations

import numpy as np

from services.messages import Clearance, CollisionSummary, PairDistance, RobotState, trusted

from . import sweep
from .verdict import VerdictTracker
from .world import CollisionWorld

CLOSEST = 5  # pairs listed in each Clearance, nearest first


class ClearanceChecker:
    def __init__(self, world: CollisionWorld, mission_id: str, safety_clearance: float,
                 closest: int = CLOSEST, broad: bool | None = None) -> None:
        """`broad`: the broad phase (True), the exhaustive check (False), or the broad phase
        wherever the extension is built (None)."""
        self.world = world
        self.mission_id = mission_id
        self.margin = float(safety_clearance)
        self.closest = max(1, min(closest, world.n_pairs))
        self.tracker = VerdictTracker(world.names, safety_clearance)
        use = sweep.available() if broad is None else broad
        self.sweep = sweep.Sweep(world, self.margin, self.closest) if use else None
        # Every pair's distance at the last state: with the broad phase, a lower bound (above
        # the margin and the closest) for the pairs it did not need.
        self.last_distances: np.ndarray | None = None
        self._last_q: np.ndarray | list[float] | None = None

    def configuration(self, state: RobotState) -> np.ndarray:
        """Pinocchio's q: base position, base quaternion (x, y, z, w, as on the wire), joints."""
        b = state.base
        return np.array([*b.position, *b.quaternion, *state.q])

    def check(self, state: RobotState) -> Clearance:
        if self.sweep is not None:
            b = state.base
            q = [*b.position, *b.quaternion, *state.q]  # read as is by the C++: no array built
            d, nearest = self.sweep.check(q)
            # A first crossing interpolates each crossing pair from the previous state, where
            # the broad phase may have left it at its bound: the exhaustive distances there
            # (at most twice a mission: first contact, first violation).
            if self._last_q is not None and self.tracker.crossing_due(nearest[0][1]):
                self.tracker.refine_previous(self.world.distances(np.array(self._last_q)))
        else:
            q = self.configuration(state)
            d = self.world.distances(q)
            order = np.argsort(d, kind="stable")[:self.closest]  # ties: the lower pair index
            nearest = [(int(k), float(d[k]), *self.world.witness(int(k))) for k in order]
        self._last_q = q
        self.last_distances = d
        self.tracker.update(state.t, d, nearest[0][0])
        names = self.world.names
        pairs = [trusted(PairDistance, dict(a=names[k][0], b=names[k][1], distance=v, point_a=pa,
                                            point_b=pb)) for k, v, pa, pb in nearest]
        m = pairs[0].distance
        # Built from checked numbers at the state rate: no validation (tests validate them).
        return trusted(Clearance, dict(
            mission_id=self.mission_id, seq=state.seq, t=state.t, min_distance=m,
            closest=pairs[0], in_collision=m <= 0.0, below_margin=m < self.margin,
            closest_pairs=pairs))

    def summary(self) -> CollisionSummary | None:
        return self.tracker.summary()
