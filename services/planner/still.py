"""The drift-minimising approach (`type: approach`, `minimise: base-rotation`): a joint path
from the initial joints to a configuration that puts the probe at the circle's start, chosen
to turn the carrier as little as possible.

Physics. With zero momentum the base's body angular velocity is ω = G_ω(θ) θ̇, G_ω the angular
rows of G (services.floating.maps). Along a joint path θ(s), s ∈ [0, 1], the base attitude obeys

    R' = R [G_ω(θ(s)) θ'(s)]×,

a path integral: independent of the timing, but not only of the ends (the form G_ω dθ is not
integrable: free-floating non-holonomy), so a path can be chosen that turns the carrier far less
than the straight line does. The base position needs no integral: the system's centre of mass c
does not move, so p_b = c − R c_b(θ) (c_b: the CoM in the base frame, base at the identity).

Family. A polyline in joint space θ0 → v_1 → … → v_K → θf (K = VIA_POINTS), flown as a
PlannedJoints path (quintic in time on each piece, at rest at each vertex). The controller holds
its rates over a step, so it moves along chords of the sampled reference; the samples of a
straight piece lie on it, so the flown path is the planned one, and so is its attitude up to the
integrators' errors (both 4th order). The joint limits are a box, which is convex: vertices
inside it keep the whole path inside.

Problem. Variables x = (v_1, …, v_K, θf) ∈ R^{n(K+1)}; pieces (a_k, b_k), Δ_k = b_k − a_k:

    minimise    |φ(x)|² / Φ² + ε Σ_k |Δ_k / θ̇_max|²,    φ = log(R_0ᵀ R_end(x))
    subject to  the probe at θf, the base at R_end(x) (and c), on the circle's start with the
                approach's orientation: 6 equalities, so the circle starts exactly there
                |Δ_k,j| ≤ ρ θ̇_max,j T_k / 1.875        (the quintic's peak rate is 1.875 Δ/T)
                lower ≤ v_k, θf ≤ upper                   (joint limits)
                smin(node) ≥ margin + CLEARANCE_BUFFER    at every Magnus node of the path

with smin = −σ log Σ_pairs exp(−d_pair/σ) ≤ min d, a smooth and conservative minimum over the
collision world's pairs. The ε term (a rate-weighted path energy) only picks, among paths of
about the same drift, the shorter one. SLSQP, from the straight-line approach's joints (their
path is collision-free where the straight-line mission is), with the gradients below.

Gradients. Each piece is integrated on its own (Magnus, 4th order, SUBSTEPS steps), R_k(s_j)
with R_k(0) = I. Its body-frame sensitivities η_k(s_j) = log(R_k(s_j)ᵀ R̃_k(s_j)) / h with
respect to its 2n end coordinates come from forward differences (one integration of the piece
per coordinate: no piece depends on another's). They compose exactly: with A_k = R_1⋯R_{k−1} the
attitude when piece k starts,

    η(A_k R_k(s)) = R_k(s)ᵀ η(A_k) + η_k(s),     η(A_{k+1}) = R_k(1)ᵀ η(A_k) + η_k(1),

and dφ = Jlog3(R_end) η(R_end). For the probe at θf, with r = p_e − c_b and R_eb (base frame,
base at the identity) and R_w = R_0 R_end:

    p = c + R_w r:      dp = R_w (−[r]× η + (J_v − J_c) dθf)
    R_e = R_w R_eb:     d log(R_goalᵀ R_e) = Jlog3(R_goalᵀ R_e) R_ebᵀ (η + J_ω dθf)

(J_v, J_ω: the probe's frame Jacobian with the base fixed, J_c: the CoM's). A pair's signed
distance d = nᵀ(p_b − p_a) between its witness points (n = (p_b − p_a)/d) changes by
nᵀ(J_pb − J_pa) v, the witness points' Jacobians on their bodies times Pinocchio's velocity v;
a node's local coordinates (dθ, η) give v = [−J_c dθ + [c_b]× η; η; dθ] (the base keeps the
CoM in place). tests/test_still.py checks every gradient against finite differences.

Landing. The search's integrator is coarse (SUBSTEPS per piece); the end is then settled with
FINE_SUBSTEPS per piece, which agrees with the flight's 1 kHz Magnus steps to ~1e-12: θf is
re-solved (Newton on the fixed-attitude probe map above) for the attitude the path leaves, the
path's attitude recomputed, and so on (a contraction: θf moves the attitude little) until the
probe lands within LANDING_TOLERANCE of the circle's start.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from scipy.optimize import minimize

from services.collision import CollisionWorld
from services.floating import FreeFloating
from services.floating.dynamics import FreeFloatingDynamics
from services.messages.segments import QUINTIC_PEAK_RATE
from services.messages.segments.profiles import quintic
from services.robot import Robot

VIA_POINTS = 4  # K: the polyline has K + 1 pieces
SUBSTEPS = 6  # Magnus steps (and clearance nodes) per piece while searching
FINE_SUBSTEPS = 48  # Magnus steps per piece when landing
FINE_CLEARANCE = 24  # clearance samples per piece in the final check
RATE_MARGIN = 0.9  # ρ: the planned peak rate stays under this share of the velocity limit
TORQUE_MARGIN = 0.9  # the planned torques stay under this share of the effort limit
CLEARANCE_BUFFER = 0.005  # m over the mission's safety clearance, at the nodes
SOFTMIN = 0.003  # m, σ of the smooth minimum over the pairs
PHI_SCALE = math.radians(3.0)  # Φ
ENERGY_WEIGHT = 1e-4  # ε
FD_STEP = 1e-7  # rad, the pieces' forward differences
LANDING_TOLERANCE = 1e-9  # m (and rad)
MAX_ITERATIONS = 60
LINE_STEPS = 60  # resolved-rate steps of the straight-line approach the search starts from


class NoStillPath(ValueError):
    """The search found no path that keeps every constraint; `reason` is a failure reason."""

    def __init__(self, reason: str, message: str) -> None:
        super().__init__(message)
        self.reason = reason


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a × b of 3-vectors (np.cross costs ~20 µs a call; this runs every Magnus step)."""
    a1, a2, a3 = a.tolist()
    b1, b2, b3 = b.tolist()
    return np.array([a2 * b3 - a3 * b2, a3 * b1 - a1 * b3, a1 * b2 - a2 * b1])


def piece_rotations(ff: FreeFloating, a: np.ndarray, b: np.ndarray, steps: int) -> np.ndarray:
    """R(s_j), j = 0 … steps, of the base over the straight joint piece a → b, R(0) = I:
    R' = R [G_ω(a + sΔ) Δ]×, Magnus steps ξ = h/6 (ω0 + 4ω_m + ω1) + h²/12 ω0 × ω1."""
    delta = b - a
    h = 1.0 / steps
    out = np.empty((steps + 1, 3, 3))
    out[0] = np.eye(3)
    w0 = ff.base_map(a)[3:] @ delta
    for j in range(steps):
        s = j * h
        wm = ff.base_map(a + (s + 0.5 * h) * delta)[3:] @ delta
        w1 = ff.base_map(a + (s + h) * delta)[3:] @ delta
        xi = (h / 6.0) * (w0 + 4.0 * wm + w1) + (h * h / 12.0) * cross(w0, w1)
        out[j + 1] = out[j] @ pin.exp3(xi)
        w0 = w1
    return out


def path_rotation(ff: FreeFloating, points: list[np.ndarray], steps: int) -> np.ndarray:
    """The base's attitude change R_0ᵀ R_end over the polyline through `points`."""
    rot = np.eye(3)
    for a, b in zip(points[:-1], points[1:], strict=True):
        rot = rot @ piece_rotations(ff, a, b, steps)[-1]
    return rot


class ProbeMap:
    """The probe's world pose at joints θ with the base at attitude R and the system's centre of
    mass at c (the base position follows): p = c + R (p_e(θ) − c_b(θ)), R_e = R R_eb(θ).
    Not thread-safe (it owns a pin.Data)."""

    def __init__(self, robot: Robot, com: np.ndarray) -> None:
        self.robot = robot
        self.model = robot.model
        self.data = robot.model.createData()
        self.com = com
        self._q = pin.neutral(self.model)

    def local(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(p_e − c_b, R_eb, c_b) in the base frame."""
        m, d, q = self.model, self.data, self._q
        q[7:] = theta
        pin.framesForwardKinematics(m, d, q)
        c = pin.centerOfMass(m, d, q, False)
        f = d.oMf[self.robot.ee_frame_id]
        return f.translation - c, f.rotation.copy(), c.copy()

    def jacobians(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(J_v − J_c, J_ω, J_c) with the base fixed at the identity (n columns each)."""
        m, d, q = self.model, self.data, self._q
        q[7:] = theta
        jc = pin.jacobianCenterOfMass(m, d, q, False)[:, 6:].copy()
        pin.computeJointJacobians(m, d, q)
        pin.updateFramePlacements(m, d)
        j = pin.getFrameJacobian(m, d, self.robot.ee_frame_id, pin.LOCAL_WORLD_ALIGNED)
        return j[:3, 6:] - jc, j[3:, 6:], jc

    def pose(self, theta: np.ndarray, rot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        r, reb, _ = self.local(theta)
        return self.com + rot @ r, rot @ reb

    def base(self, theta: np.ndarray, rot: np.ndarray) -> pin.SE3:
        """The base pose at θ and attitude R: the one that keeps the CoM at c."""
        _, _, cb = self.local(theta)
        return pin.SE3(rot, self.com - rot @ cb)

    def solve(self, theta: np.ndarray, rot: np.ndarray, goal_p: np.ndarray, goal_r: np.ndarray,
              iterations: int = 60, tolerance: float = 1e-13) -> tuple[np.ndarray, float]:
        """θ with the probe at (goal_p, goal_r) for the base attitude R: Newton from `theta`,
        steps capped at 0.2 rad. Returns (θ, the residual's norm)."""
        err = math.inf
        for _ in range(iterations):
            p, re = self.pose(theta, rot)
            e = np.concatenate([goal_p - p, pin.log3(goal_r @ re.T)])
            err = float(np.linalg.norm(e))
            if err < tolerance:
                break
            jv, jw, _ = self.jacobians(theta)
            step = np.linalg.lstsq(np.vstack([rot @ jv, rot @ jw]), e, rcond=None)[0]
            size = float(np.abs(step).max())
            theta = theta + (step * (0.2 / size) if size > 0.2 else step)
        return theta, err


class ClearanceField:
    """The smooth minimum distance over the collision world's pairs at (θ, base attitude R),
    the base where it keeps the CoM, and its gradient in (dθ, η) (the module's docstring)."""

    def __init__(self, world: CollisionWorld, probe: ProbeMap) -> None:
        self.world = world
        self.probe = probe
        self.robot = probe.robot
        self.data = self.robot.model.createData()

    def distances(self, theta: np.ndarray, rot: np.ndarray) -> np.ndarray:
        base = self.probe.base(theta, rot)
        return self.world.distances(self.robot.configuration(base, theta))

    @staticmethod
    def softmin(d: np.ndarray) -> tuple[float, np.ndarray]:
        """−σ log Σ exp(−d/σ) (≤ min d, within σ log #pairs) and its weights ∂/∂d."""
        low = float(d.min())
        w = np.exp(-(d - low) / SOFTMIN)
        total = float(w.sum())
        return low - SOFTMIN * math.log(total), w / total

    def value(self, theta: np.ndarray, rot: np.ndarray) -> float:
        return self.softmin(self.distances(theta, rot))[0]

    def gradient(self, theta: np.ndarray, rot: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
        """(smin, ∂smin/∂θ, ∂smin/∂η)."""
        robot, world, n = self.robot, self.world, self.robot.n
        base = self.probe.base(theta, rot)
        q = robot.configuration(base, theta)
        dists = world.distances(q)
        value, weights = self.softmin(dists)
        m, d = robot.model, self.data
        pin.computeJointJacobians(m, d, q)
        grad_v = np.zeros(6 + n)
        for k in np.flatnonzero(weights > 1e-9):
            pair = world.pairs[k]
            pa, pb = (np.array(p) for p in world.witness(int(k)))
            if abs(dists[k]) < 1e-12:
                continue  # touching: no direction (the bound keeps the search far from it)
            # n = (p_b − p_a)/d, for a penetration (d < 0) too: its witness points swap sides.
            normal = (pb - pa) / dists[k]
            grad_v += weights[k] * normal @ (self._point_jacobian(world.shapes[pair.b].joint, pb)
                                             - self._point_jacobian(world.shapes[pair.a].joint, pa))
        _, _, jc = self.probe.jacobians(theta)
        _, _, cb = self.probe.local(theta)
        g_theta = grad_v[6:] - grad_v[:3] @ jc
        g_eta = grad_v[:3] @ pin.skew(cb) + grad_v[3:6]
        return value, g_theta, g_eta

    def _point_jacobian(self, joint: int, point: np.ndarray) -> np.ndarray:
        """World velocity of a point fixed to `joint`'s body, per unit of Pinocchio's v."""
        if joint == 0:
            return np.zeros((3, self.robot.model.nv))
        j = pin.getJointJacobian(self.robot.model, self.data, joint, pin.LOCAL_WORLD_ALIGNED)
        lever = point - self.data.oMi[joint].translation
        return j[:3] - pin.skew(lever) @ j[3:]


@dataclass
class StillApproachProblem:
    """What the search needs: where the approach starts (base pose, joints), where the probe
    must arrive, the time of each piece, and the collision world with its margin (None: a
    robot without collision shapes)."""

    robot: Robot
    ff: FreeFloating
    base: pin.SE3
    theta0: np.ndarray
    goal_p: np.ndarray  # the circle's start
    goal_r: np.ndarray  # the probe's orientation, held from the approach's start
    step: float  # s per piece
    world: CollisionWorld | None = None
    margin: float = 0.05  # m, the mission's safety clearance


@dataclass
class StillApproach:
    waypoints: list[np.ndarray]  # θ0, the via points, θf
    base_end: pin.SE3  # where the path leaves the base
    probe_p: np.ndarray  # the probe at the end (within LANDING_TOLERANCE of the goal)
    probe_r: np.ndarray
    rotation: float  # rad, the base's attitude change over the path (predicted)
    line_rotation: float  # rad, the same over the straight-line approach (predicted)
    min_clearance: float | None  # m, the smallest pair distance along the path (sampled)
    peak_rate_ratio: float  # max |θ̇| / velocity limit
    peak_torque_ratio: float  # max |τ| / effort limit (sampled)
    iterations: int
    evaluations: int


class _Search:
    """The SLSQP problem of the module's docstring: values and gradients, cached per x."""

    def __init__(self, p: StillApproachProblem) -> None:
        self.p = p
        self.n = p.robot.n
        self.pieces = VIA_POINTS + 1
        self.nx = self.n * self.pieces
        self.r0 = p.base.rotation
        self.probe = ProbeMap(p.robot, p.base.act(p.ff.evaluate(p.theta0).com))
        self.field = None if p.world is None else ClearanceField(p.world, self.probe)
        self.rate = p.robot.rate_limit
        self.max_delta = RATE_MARGIN * self.rate * p.step / QUINTIC_PEAK_RATE
        self.bound = p.margin + CLEARANCE_BUFFER
        self._values: tuple[bytes, dict] | None = None
        self._grads: tuple[bytes, dict] | None = None
        self.evaluations = 0
        self.best: tuple[float, np.ndarray] | None = None  # the best nearly feasible x seen
        self.line_rotation = math.nan

    # -- layout
    def points(self, x: np.ndarray) -> list[np.ndarray]:
        return [self.p.theta0, *x.reshape(self.pieces, self.n)]

    def columns(self, k: int) -> tuple[slice | None, slice]:
        """Where piece k's start and end sit in x (its start is θ0 for k = 0: no columns)."""
        a = None if k == 0 else slice((k - 1) * self.n, k * self.n)
        return a, slice(k * self.n, (k + 1) * self.n)

    def line_path(self, steps: int = LINE_STEPS) -> np.ndarray:
        """The joints along the straight-line approach (the probe on the segment to the
        circle's start, its orientation held), as the flight moves them: resolved-rate steps
        θ ← θ + J*⁻¹ e towards the pose at s_k = k/steps (and one correction), the base carried
        along by Magnus steps. Rows θ(s_k), k = 0 … steps; sets line_rotation."""
        p, ff = self.p, self.p.ff
        rot = self.r0.copy()
        theta = p.theta0.copy()
        start, _ = self.probe.pose(theta, rot)
        out = [theta]
        for k in range(1, steps + 1):
            goal = start + (k / steps) * (p.goal_p - start)
            for _ in range(2):
                probe, re = self.probe.pose(theta, rot)
                e = np.concatenate([goal - probe, pin.log3(p.goal_r @ re.T)])
                jac = ff.evaluate(theta).jacobian
                step = np.linalg.lstsq(np.vstack([rot @ jac[:3], rot @ jac[3:]]), e, rcond=None)[0]
                rot = rot @ piece_rotations(ff, theta, theta + step, 1)[-1]
                theta = theta + step
            out.append(theta)
        self.line_rotation = float(np.linalg.norm(pin.log3(self.r0.T @ rot)))
        return np.array(out)

    def start_point(self) -> np.ndarray:
        """x on the straight-line approach's joints: its vertices at s = k / pieces."""
        path = self.line_path()
        last = len(path) - 1
        return np.concatenate([path[round(last * (k + 1) / self.pieces)] for k in range(self.pieces)])

    # -- values
    def values(self, x: np.ndarray) -> dict:
        key = x.tobytes()
        if self._values is not None and self._values[0] == key:
            return self._values[1]
        self.evaluations += 1
        pts = self.points(x)
        rots = [piece_rotations(self.p.ff, a, b, SUBSTEPS) for a, b in zip(pts[:-1], pts[1:], strict=True)]
        starts = [np.eye(3)]
        for r in rots:
            starts.append(starts[-1] @ r[-1])
        phi = pin.log3(starts[-1])
        p, re = self.probe.pose(pts[-1], self.r0 @ starts[-1])
        landing = np.concatenate([p - self.p.goal_p, pin.log3(self.p.goal_r.T @ re)])
        out = {"points": pts, "rots": rots, "starts": starts, "phi": phi, "landing": landing}
        if self.field is not None:
            out["nodes"] = [(k, j, a + (j / SUBSTEPS) * (b - a), self.r0 @ starts[k] @ rots[k][j])
                            for k, (a, b) in enumerate(zip(pts[:-1], pts[1:], strict=True))
                            for j in range(1, SUBSTEPS + 1)]
            out["clearance"] = np.array([self.field.value(th, rw) for _, _, th, rw in out["nodes"]])
        self._remember(x, out)
        self._values = (key, out)
        return out

    def _remember(self, x: np.ndarray, v: dict) -> None:
        """Keep the best x that lands nearly (the landing settles the rest) and keeps its
        bounds: a fallback should SLSQP end somewhere infeasible."""
        pts = v["points"]
        ok = float(np.abs(v["landing"]).max()) < 1e-3 and all(
            (np.abs(b - a) <= self.max_delta + 1e-9).all() for a, b in zip(pts[:-1], pts[1:], strict=True))
        if ok and "clearance" in v:
            ok = float(v["clearance"].min()) >= self.bound - 1e-4
        size = float(np.linalg.norm(v["phi"]))
        if ok and (self.best is None or size < self.best[0]):
            self.best = (size, x.copy())

    def objective(self, x: np.ndarray) -> float:
        v = self.values(x)
        pts = v["points"]
        energy = sum(float((((b - a) / self.rate) ** 2).sum())
                     for a, b in zip(pts[:-1], pts[1:], strict=True))
        return float(v["phi"] @ v["phi"]) / PHI_SCALE**2 + ENERGY_WEIGHT * energy

    # -- gradients
    def gradients(self, x: np.ndarray) -> dict:
        key = x.tobytes()
        if self._grads is not None and self._grads[0] == key:
            return self._grads[1]
        v = self.values(x)
        pts, rots = v["points"], v["rots"]
        # η of A_k (the attitude when piece k starts) and of every node, as rows over x
        eta_start = np.zeros((3, self.nx))
        eta_nodes = []
        for k, (a, b) in enumerate(zip(pts[:-1], pts[1:], strict=True)):
            sens = self._piece_sensitivity(a, b, rots[k])  # (steps + 1, 3, 2n)
            ca, cb = self.columns(k)
            for j in range(1, SUBSTEPS + 1):
                row = rots[k][j].T @ eta_start
                if ca is not None:
                    row[:, ca] += sens[j][:, : self.n]
                row[:, cb] += sens[j][:, self.n :]
                eta_nodes.append(row)
            eta_start = eta_nodes[-1]
        out = {"phi": pin.Jlog3(v["starts"][-1]) @ eta_start,
               "landing": self._landing_jacobian(v, eta_start)}
        if self.field is not None:
            out["clearance"] = self._clearance_jacobian(v, eta_nodes)
        self._grads = (key, out)
        return out

    def _piece_sensitivity(self, a: np.ndarray, b: np.ndarray, rots: np.ndarray) -> np.ndarray:
        n = self.n
        out = np.zeros((SUBSTEPS + 1, 3, 2 * n))
        for i in range(2 * n):
            a2, b2 = a.copy(), b.copy()
            (a2 if i < n else b2)[i % n] += FD_STEP
            moved = piece_rotations(self.p.ff, a2, b2, SUBSTEPS)
            for j in range(1, SUBSTEPS + 1):
                out[j, :, i] = pin.log3(rots[j].T @ moved[j]) / FD_STEP
        return out

    def _landing_jacobian(self, v: dict, eta_end: np.ndarray) -> np.ndarray:
        theta_f = v["points"][-1]
        rw = self.r0 @ v["starts"][-1]
        r, reb, _ = self.probe.local(theta_f)
        jv, jw, _ = self.probe.jacobians(theta_f)
        _, re = self.probe.pose(theta_f, rw)
        jlog = pin.Jlog3(self.p.goal_r.T @ re) @ reb.T
        out = np.zeros((6, self.nx))
        out[:3] = -rw @ pin.skew(r) @ eta_end
        out[3:] = jlog @ eta_end
        cf = slice(self.nx - self.n, self.nx)
        out[:3, cf] += rw @ jv
        out[3:, cf] += jlog @ jw
        return out

    def _clearance_jacobian(self, v: dict, eta_nodes: list[np.ndarray]) -> np.ndarray:
        assert self.field is not None
        out = np.zeros((len(v["nodes"]), self.nx))
        for i, (k, j, theta, rw) in enumerate(v["nodes"]):
            _, g_theta, g_eta = self.field.gradient(theta, rw)
            s = j / SUBSTEPS
            ca, cb = self.columns(k)
            row = g_eta @ eta_nodes[i]
            if ca is not None:
                row[ca] += (1.0 - s) * g_theta
            row[cb] += s * g_theta
            out[i] = row
        return out

    def objective_gradient(self, x: np.ndarray) -> np.ndarray:
        v, g = self.values(x), self.gradients(x)
        grad = 2.0 * v["phi"] @ g["phi"] / PHI_SCALE**2
        pts = v["points"]
        for k, (a, b) in enumerate(zip(pts[:-1], pts[1:], strict=True)):
            w = 2.0 * ENERGY_WEIGHT * (b - a) / self.rate**2
            ca, cb = self.columns(k)
            if ca is not None:
                grad[ca] -= w
            grad[cb] += w
        return grad

    def delta_matrix(self) -> tuple[np.ndarray, np.ndarray]:
        """(D, o) with D x − o = the pieces' Δ, stacked."""
        d = np.zeros((self.nx, self.nx))
        for k in range(self.pieces):
            ca, cb = self.columns(k)
            d[cb, cb] = np.eye(self.n)
            if ca is not None:
                d[cb, ca] = -np.eye(self.n)
        return d, np.concatenate([self.p.theta0, np.zeros(self.nx - self.n)])


def plan_still_approach(p: StillApproachProblem) -> StillApproach:
    """The search of the module's docstring. Raises NoStillPath when no path it found keeps
    every constraint (landing, rates, joint limits, clearance, torques)."""
    s = _Search(p)
    _, err = s.probe.solve(p.theta0.copy(), s.r0, p.goal_p, p.goal_r)
    if err > 1e-9:
        raise NoStillPath("unreachable", "no joint configuration puts the probe at the circle's "
                          f"start with the approach's orientation (residual {err:.2e})")
    x0 = s.start_point()
    d, off = s.delta_matrix()
    limit = np.tile(s.max_delta, s.pieces)
    constraints = [
        {"type": "eq", "fun": lambda x: s.values(x)["landing"],
         "jac": lambda x: s.gradients(x)["landing"]},
        # |Δ| ≤ max_delta as two linear inequalities per piece and joint
        {"type": "ineq", "fun": lambda x: np.concatenate([limit - (d @ x - off), limit + (d @ x - off)]),
         "jac": lambda x: np.vstack([-d, d])},
    ]
    if s.field is not None:
        constraints.append({"type": "ineq", "fun": lambda x: s.values(x)["clearance"] - s.bound,
                            "jac": lambda x: s.gradients(x)["clearance"]})
    lower, upper = np.tile(p.robot.lower, s.pieces), np.tile(p.robot.upper, s.pieces)
    res = minimize(s.objective, x0, jac=s.objective_gradient, method="SLSQP",
                   bounds=list(zip(lower, upper, strict=True)), constraints=constraints,
                   options={"maxiter": MAX_ITERATIONS, "ftol": 1e-7})
    # SLSQP's answer, else the best nearly feasible point it passed, else where it started.
    candidates = [np.clip(res.x, lower, upper)]
    if s.best is not None:
        candidates.append(s.best[1])
    candidates.append(x0)
    failure: NoStillPath | None = None
    for x in candidates:
        try:
            return _land(s, x, res.nit)
        except NoStillPath as err:
            failure = failure or err
    assert failure is not None
    raise failure


def _land(s: _Search, x: np.ndarray, iterations: int) -> StillApproach:
    """Settle θf with the fine integrator (the module's docstring, Landing), then check what
    the flight will check."""
    p = s.p
    pts = s.points(x)
    theta_f, err = pts[-1], math.inf
    for _ in range(20):
        rot = s.r0 @ path_rotation(p.ff, pts, FINE_SUBSTEPS)
        theta_f, _ = s.probe.solve(theta_f, rot, p.goal_p, p.goal_r)
        pts[-1] = theta_f
        rot = s.r0 @ path_rotation(p.ff, pts, FINE_SUBSTEPS)
        probe_p, probe_r = s.probe.pose(theta_f, rot)
        err = max(float(np.linalg.norm(probe_p - p.goal_p)),
                  float(np.linalg.norm(pin.log3(p.goal_r.T @ probe_r))))
        if err < LANDING_TOLERANCE:
            break
    if err > 1e-7:
        raise NoStillPath("unreachable", "the path does not land on the circle's start "
                          f"({err:.2e} m off after settling its end)")
    rate = max(float((QUINTIC_PEAK_RATE * np.abs(b - a) / p.step / p.robot.rate_limit).max())
               for a, b in zip(pts[:-1], pts[1:], strict=True))
    if rate > 1.0:
        raise NoStillPath("rate-limit", f"the path needs {rate:.2f} times a joint's velocity "
                          "limit in the approach's time: give the approach a longer duration")
    joints = np.array(pts)
    if ((joints < p.robot.lower) | (joints > p.robot.upper)).any():
        raise NoStillPath("joint-limit", "the path leaves the joint limits")
    clearance = _clearance_along(s, pts)
    if clearance is not None and clearance < p.margin:
        raise NoStillPath("collision", f"no path found that keeps the {p.margin:g} m safety "
                          f"clearance (it comes within {clearance * 1000:.1f} mm)")
    torque = peak_torque_ratio(p.robot, p.ff, pts, p.step)
    if torque > TORQUE_MARGIN:
        raise NoStillPath("torque-limit", f"the path needs {torque:.0%} of a joint's effort "
                          "limit: give the approach a longer duration")
    return StillApproach(
        waypoints=pts, base_end=s.probe.base(theta_f, rot), probe_p=probe_p, probe_r=probe_r,
        rotation=float(np.linalg.norm(pin.log3(s.r0.T @ rot))), line_rotation=s.line_rotation,
        min_clearance=clearance, peak_rate_ratio=rate, peak_torque_ratio=torque,
        iterations=iterations, evaluations=s.evaluations)


def _clearance_along(s: _Search, pts: list[np.ndarray]) -> float | None:
    """The smallest distance of any pair along the path, FINE_CLEARANCE samples a piece."""
    if s.field is None:
        return None
    low, start = math.inf, s.r0
    for a, b in zip(pts[:-1], pts[1:], strict=True):
        rots = piece_rotations(s.p.ff, a, b, FINE_CLEARANCE)
        for j in range(FINE_CLEARANCE + 1):
            theta = a + (j / FINE_CLEARANCE) * (b - a)
            low = min(low, float(s.field.distances(theta, start @ rots[j]).min()))
        start = start @ rots[-1]
    return low


def peak_torque_ratio(robot: Robot, ff: FreeFloating, pts: list[np.ndarray], step: float,
                      per_piece: int = 32) -> float:
    """max |τ| / effort limit along the planned motion: on a piece θ = a + s(t/T)Δ with the
    quintic s, so θ̇ = ṡΔ/T and θ̈ = s̈Δ/T²; τ from the free-floating inverse dynamics
    (services.floating.dynamics) with the base twist G θ̇."""
    dyn = FreeFloatingDynamics(robot)
    worst = 0.0
    for a, b in zip(pts[:-1], pts[1:], strict=True):
        delta = b - a
        for u in np.linspace(0.0, 1.0, per_piece + 1):
            sv, ds, dds = quintic(float(u))
            theta = a + sv * delta
            rates, accel = (ds / step) * delta, (dds / step**2) * delta
            tau = dyn.torques(theta, ff.base_map(theta) @ rates, rates, accel)
            worst = max(worst, float((np.abs(tau) / robot.effort_limit).max()))
    return worst
