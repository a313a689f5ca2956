"""One mission's clearance check: a RobotState in, a Clearance out (or, for the bus, a
Configuration in and the Clearance's bytes out); the verdict at the end.

Per state either the broad phase (sweep.py, compiled: exact distances only for the pairs that
can be below the margin or among the closest) or the exhaustive check (every pair; the oracle,
and the check where the extension is not built). Both give the same Clearances and the same
verdict, float for float (tests/test_collision_sweep.py).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pinocchio as pin
import pydantic_core

from services import native
from services.coverage import CoverageTracker
from services.messages import (
    Clearance,
    CollisionSummary,
    CoverageUpdate,
    PairDistance,
    RobotState,
    encode,
    trusted,
)

from . import sweep
from .coverage_updates import CoverageUpdates
from .verdict import VerdictTracker
from .world import CollisionWorld

CLOSEST = 5  # pairs listed in each Clearance, nearest first


class Configuration(NamedTuple):
    """A state as the check needs it: its seq, its time, Pinocchio's q (base position, base
    quaternion x, y, z, w as on the wire, joints), and where the target is if it moves
    (position and quaternion; None: at its plan's pose, where the world holds it)."""

    seq: int
    t: float
    q: list[float]
    target: list[float] | None = None


def configuration_of(state: RobotState) -> Configuration:
    b = state.base
    tp = state.target_pose
    return Configuration(state.seq, state.t, [*b.position, *b.quaternion, *state.q],
                         None if tp is None else [*tp.position, *tp.quaternion])


def configurations_of(payload: bytes, mission_id: str) -> list[Configuration] | None:
    """A block of the mission's RobotState lines as Configurations, read without pydantic
    (services.native.state_numbers: the same numbers), or None: then decode each line."""
    rows = native.state_numbers(payload, mission_id)
    if rows is None:
        return None
    seqs, ts = rows[:, native.S_SEQ].astype(int).tolist(), rows[:, native.S_T].tolist()
    qs = np.hstack([rows[:, native.S_BASE], rows[:, native.S_BASE_Q], rows[:, native.S_Q:]]).tolist()
    return [Configuration(*c) for c in zip(seqs, ts, qs, strict=True)]


class ClearanceLine(NamedTuple):
    """A Clearance as the bus carries it (its JSON bytes), with what the flight (and
    simulate's trace) reads of it."""

    seq: int
    t: float
    in_collision: bool
    line: bytes
    min_distance: float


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
        # Whether check_line writes the Clearance's bytes compiled: asked once (the settings'
        # lookup was ~4 % of simulate's time asked at every state).
        self._compiled_line = native.available()
        # Every pair's distance at the last state: with the broad phase, a lower bound (above
        # the margin and the closest) for the pairs it did not need.
        self.last_distances: np.ndarray | None = None
        self._last_q: list[float] | None = None
        self._nq = world.nq
        # What every Clearance line of the mission starts with, and the pairs' names, in JSON.
        self._head = b'{"mission_id":' + pydantic_core.to_json(mission_id) + b',"seq":'
        self._names_json = [(pydantic_core.to_json(a), pydantic_core.to_json(b)) for a, b in world.names]
        self.coverage: CoverageTracker | None = None  # the plan's coverage (checker_for)
        self.coverage_updates: CoverageUpdates | None = None  # its looks for the bus
        self.last_t: float | None = None  # the last state checked
        self._coverage_out: list[CoverageUpdate] = []  # due, not taken yet

    def check(self, state: RobotState) -> Clearance:
        c = configuration_of(state)
        return self._clearance(c, self._nearest(c))

    def contact(self, c: Configuration) -> Clearance | None:
        """`check` for a flight nobody watches (a sweep's run): the verdict (and the coverage)
        updated as `check` updates them, the Clearance built only for a state in contact (what
        ends the flight and its summary)."""
        nearest = self._nearest(c)
        return self._clearance(c, nearest) if nearest[0][1] <= 0.0 else None

    def check_line(self, c: Configuration) -> ClearanceLine:
        """`check` as the bus carries it: the Clearance's bytes, written by the compiled writer
        straight from the check's numbers (native/clearance_line.cpp) wherever the compiled core
        is used, else encoded from the Clearance (the oracle: the same bytes)."""
        nearest = self._nearest(c)
        if self._compiled_line:
            line = native.clearance_line(self._head, c.seq, c.t, nearest, self._names_json, self.margin)
            return ClearanceLine(c.seq, c.t, nearest[0][1] <= 0.0, line, nearest[0][1])
        clearance = self._clearance(c, nearest)
        return ClearanceLine(c.seq, c.t, clearance.in_collision, encode(clearance),
                             clearance.min_distance)

    def _nearest(self, c: Configuration) -> list[sweep.Near]:
        """The closest pairs at the configuration, nearest first; the verdict updated."""
        if len(c.q) < self._nq:  # a robot's reaction wheels: their rotors carry no shape
            c = c._replace(q=c.q + [0.0] * (self._nq - len(c.q)))
        if c.target is not None:  # the target moved: the robot seen from where it was
            c = c._replace(q=self._seen_from_target(c))
        if self.sweep is not None:
            d, nearest = self.sweep.check(c.q)  # the list read as is by the C++: no array built
            # A first crossing interpolates each crossing pair from the previous state, where
            # the broad phase may have left it at its bound: the exhaustive distances there
            # (at most twice a mission: first contact, first violation).
            if self._last_q is not None and self.tracker.crossing_due(nearest[0][1]):
                self.tracker.refine_previous(self.world.distances(np.array(self._last_q)))
        else:
            d = self.world.distances(np.array(c.q))
            order = np.argsort(d, kind="stable")[:self.closest]  # ties: the lower pair index
            nearest = [(int(k), float(d[k]), *self.world.witness(int(k))) for k in order]
        self._last_q = c.q
        self.last_distances = d
        self.tracker.update(c.t, d, nearest[0][0])
        self.last_t = c.t
        if self.coverage is not None:
            self.coverage.add(c.t, c.q)
            # Due state by state, whoever calls (simulate a state at a time, the service a
            # block): both paths publish the same updates.
            update = self.coverage_updates.due(c.t) if self.coverage_updates else None
            if update is not None:
                self._coverage_out.append(update)
        return nearest

    def take_coverage(self, final: bool = False) -> list[CoverageUpdate]:
        """The looks per region sample to publish (…/coverage) since the last call, if the plan
        asked for a coverage; `final`: with the last one, once every state is checked."""
        out, self._coverage_out = self._coverage_out, []
        if final and self.coverage_updates is not None and self.last_t is not None:
            out.append(self.coverage_updates.final(self.last_t))
        return out

    def _seen_from_target(self, c: Configuration) -> list[float]:
        """q with the base moved by T₀ T(t)⁻¹: where the robot is relative to the target held
        at its plan's pose T₀ (distances depend on the relative pose only)."""
        moved = pin.XYZQUATToSE3(np.array(c.target, float))
        base = pin.XYZQUATToSE3(np.array(c.q[:7], float))
        return [*pin.SE3ToXYZQUAT(self.world.target_pose * moved.inverse() * base).tolist(),
                *c.q[7:]]

    def _clearance(self, c: Configuration, nearest: list[sweep.Near]) -> Clearance:
        if c.target is not None:  # the witness points back where the target is now
            carry = pin.XYZQUATToSE3(np.array(c.target, float)) * self.world.target_pose.inverse()
            nearest = [(k, v, carry.act(np.array(pa)).tolist(), carry.act(np.array(pb)).tolist())
                       for k, v, pa, pb in nearest]
        names = self.world.names
        pairs = [trusted(PairDistance, dict(a=names[k][0], b=names[k][1], distance=v, point_a=pa,
                                            point_b=pb)) for k, v, pa, pb in nearest]
        m = pairs[0].distance
        # Built from checked numbers at the state rate: no validation (tests validate them).
        return trusted(Clearance, dict(
            mission_id=self.mission_id, seq=c.seq, t=c.t, min_distance=m,
            closest=pairs[0], in_collision=m <= 0.0, below_margin=m < self.margin,
            closest_pairs=pairs))

    def summary(self) -> CollisionSummary | None:
        """The verdict, with the coverage over the same states (if the plan asked for one)."""
        summary = self.tracker.summary()
        if summary is not None and self.coverage is not None:
            summary = summary.model_copy(update={"coverage": self.coverage.summary()})
        return summary
