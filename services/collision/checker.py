"""One mission's clearance check: a RobotState in, a Clearance out; the verdict at the end."""

from __future__ import annotations

import numpy as np

from services.messages import Clearance, CollisionSummary, PairDistance, RobotState, trusted

from .verdict import VerdictTracker
from .world import CollisionWorld

CLOSEST = 5  # pairs listed in each Clearance, nearest first


class ClearanceChecker:
    def __init__(self, world: CollisionWorld, mission_id: str, safety_clearance: float,
                 closest: int = CLOSEST) -> None:
        self.world = world
        self.mission_id = mission_id
        self.margin = float(safety_clearance)
        self.closest = max(1, min(closest, world.n_pairs))
        self.tracker = VerdictTracker(world.names, safety_clearance)
        self.last_distances: np.ndarray | None = None

    def configuration(self, state: RobotState) -> np.ndarray:
        """Pinocchio's q: base position, base quaternion (x, y, z, w, as on the wire), joints."""
        b = state.base
        return np.array([*b.position, *b.quaternion, *state.q])

    def check(self, state: RobotState) -> Clearance:
        d = self.world.distances(self.configuration(state))
        self.last_distances = d
        self.tracker.update(state.t, d)
        n = self.closest
        near = np.argpartition(d, n - 1)[:n] if n < len(d) else np.arange(len(d))
        near = near[np.argsort(d[near], kind="stable")]
        pairs = [self._pair(int(k), float(d[k])) for k in near]
        m = pairs[0].distance
        # Built from checked numbers at the state rate: no validation (tests validate them).
        return trusted(Clearance, dict(
            mission_id=self.mission_id, seq=state.seq, t=state.t, min_distance=m,
            closest=pairs[0], in_collision=m <= 0.0, below_margin=m < self.margin,
            closest_pairs=pairs))

    def _pair(self, k: int, distance: float) -> PairDistance:
        a, b = self.world.names[k]
        pa, pb = self.world.witness(k)
        return trusted(PairDistance, dict(a=a, b=b, distance=distance, point_a=pa, point_b=pb))

    def summary(self) -> CollisionSummary | None:
        return self.tracker.summary()
