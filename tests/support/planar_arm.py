"""A planar free-floating two-link arm: its URDF and an independent, closed-form oracle.

Nothing here imports the project: the oracle is derived by hand (below) and evaluated with
numpy/scipy only, so that it can validate the simulator's base drift.

Model (everything in the x-y plane, joint axes along z)
-------------------------------------------------------
Base (body 0): mass m0, CoM at the base-frame origin, inertia I0 about z, attitude φ.
Link 1: revolute about z at base-frame point a0 = (a0x, a0y); CoM at (c1, 0) in its frame,
mass m1, inertia I1 about its CoM; absolute angle φ + θ1.
Link 2: revolute about z at link-1-frame point (l1, 0); CoM at (c2, 0), mass m2, inertia I2;
absolute angle φ + θ1 + θ2. A massless frame `probe` sits at (l2, 0) on link 2.

With u1 = (cos θ1, sin θ1) and u12 = (cos(θ1+θ2), sin(θ1+θ2)), the CoMs relative to the base
CoM, in the *base* frame, are p0 = 0, p1 = a0 + c1 u1, p2 = a0 + l1 u1 + c2 u12; in the world
they are rotated by R(φ) (and translated by the base position, which drops out below).

Angular momentum
----------------
No external force and a start at rest: the linear momentum is zero, so the angular momentum
L is the same about every point, in particular about the system CoM. With ρ_i the world
position of CoM i relative to the system CoM, and M = m0 + m1 + m2,

    L = Σ m_i ρ_i × ρ̇_i + I0 φ̇ + I1 (φ̇ + θ̇1) + I2 (φ̇ + θ̇1 + θ̇2)          (2-D cross).

Lagrange's identity removes the system CoM: for any positions r_i,
Σ m_i ρ_i × ρ̇_i = (1/M) Σ_{i<j} m_i m_j d_ij × ḋ_ij with d_ij = r_j − r_i. Each d_ij is a
base-frame vector e_ij(θ) rotated by φ, so d_ij × ḋ_ij = φ̇ |e_ij|² + Σ_k (e_ij × ∂e_ij/∂θ_k) θ̇_k.
Hence L = a(θ) φ̇ + b1(θ) θ̇1 + b2(θ) θ̇2 with

    a  = I0 + I1 + I2 + (m0 m1 |e01|² + m0 m2 |e02|² + m1 m2 |e12|²) / M,
    b1 = I1 + I2 + (m0 m1 e01×∂1e01 + m0 m2 e02×∂1e02 + m1 m2 e12×∂1e12) / M,
    b2 = I2      + (m0 m2 e02×∂2e02 + m1 m2 e12×∂2e12) / M.

Writing a0 = A (cos α, sin α), using u × J v = u·v (J: +90° rotation, ∂u1/∂θ1 = J u1,
∂u12/∂θ1 = ∂u12/∂θ2 = J u12), with C1 = cos(θ1 − α), C12 = cos(θ1 + θ2 − α), C2 = cos θ2 and
d = l1 − c1:

    |e01|² = A² + c1² + 2 A c1 C1                  e01×∂1e01 = c1² + A c1 C1
    |e02|² = A² + l1² + c2² + 2 A l1 C1            e02×∂1e02 = l1² + c2² + 2 l1 c2 C2
             + 2 A c2 C12 + 2 l1 c2 C2                         + A l1 C1 + A c2 C12
    |e12|² = d² + c2² + 2 d c2 C2                  e02×∂2e02 = c2² + l1 c2 C2 + A c2 C12
    e12×∂1e12 = |e12|²                             e12×∂2e12 = c2² + d c2 C2

(e01 does not depend on θ2.) Zero momentum, L = 0, gives the base rate

    φ̇ = −(b1(θ) θ̇1 + b2(θ) θ̇2) / a(θ),

which depends on θ and θ̇ only: φ is the line integral of the 1-form −(b·dθ)/a along the
joint path, so a closed joint loop turns the base by the flux of its curl through the loop
(non-zero in general: the non-holonomic effect).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.integrate import quad, solve_ivp


@dataclass(frozen=True)
class PlanarArm:
    m0: float = 50.0
    I0: float = 8.0
    a0x: float = 0.5
    a0y: float = 0.2
    m1: float = 4.0
    l1: float = 1.0
    c1: float = 0.45
    I1: float = 0.4
    m2: float = 3.0
    c2: float = 0.4
    l2: float = 0.9
    I2: float = 0.25


def _inertial(mass: float, com_x: float, ixx: float, iyy: float, izz: float) -> str:
    return (f'<inertial><origin xyz="{com_x!r} 0 0" rpy="0 0 0"/><mass value="{mass!r}"/>'
            f'<inertia ixx="{ixx!r}" ixy="0" ixz="0" iyy="{iyy!r}" iyz="0" izz="{izz!r}"/>'
            '</inertial>')


def urdf(p: PlanarArm, name: str = "planar") -> str:
    """The arm as a URDF. Transverse inertias: a base box with Ixx, Iyy of 0.8, 0.9 × I0 and
    slender links with Ixx = 0.05 Izz, Iyy = Izz: positive and satisfying the triangle
    inequality. They cannot affect the planar motion (every ω is along z)."""
    # Motors strong enough for any arm drawn: the oracle checks the kinematics, not the motors
    # (a heavy random arm needs over 100 N m, and the mission would end torque-limit).
    limit = '<limit lower="-6.283185307179586" upper="6.283185307179586" velocity="10" effort="1e6"/>'
    return f"""<?xml version="1.0"?>
<robot name="{name}">
  <link name="base">
    {_inertial(p.m0, 0.0, 0.8 * p.I0, 0.9 * p.I0, p.I0)}
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><box size="0.8 0.8 0.8"/></geometry>
    </collision>
  </link>
  <link name="link1">{_inertial(p.m1, p.c1, 0.05 * p.I1, p.I1, p.I1)}</link>
  <link name="link2">{_inertial(p.m2, p.c2, 0.05 * p.I2, p.I2, p.I2)}</link>
  <link name="probe"/>
  <joint name="joint1" type="revolute">
    <parent link="base"/><child link="link1"/>
    <origin xyz="{p.a0x!r} {p.a0y!r} 0" rpy="0 0 0"/><axis xyz="0 0 1"/>{limit}
  </joint>
  <joint name="joint2" type="revolute">
    <parent link="link1"/><child link="link2"/>
    <origin xyz="{p.l1!r} 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>{limit}
  </joint>
  <joint name="probe_mount" type="fixed">
    <parent link="link2"/><child link="probe"/>
    <origin xyz="{p.l2!r} 0 0" rpy="0 0 0"/>
  </joint>
</robot>
"""


def coefficients(p: PlanarArm, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """a(θ), b1(θ), b2(θ) of the docstring's closed form; θ is (..., 2)."""
    th = np.asarray(theta, float)
    t1, t2 = th[..., 0], th[..., 1]
    big_a = np.hypot(p.a0x, p.a0y)
    alpha = np.arctan2(p.a0y, p.a0x)
    c1_, c12, c2_ = np.cos(t1 - alpha), np.cos(t1 + t2 - alpha), np.cos(t2)
    m0, m1, m2 = p.m0, p.m1, p.m2
    mt = m0 + m1 + m2
    l1, c1, c2, d = p.l1, p.c1, p.c2, p.l1 - p.c1
    e01 = big_a**2 + c1**2 + 2 * big_a * c1 * c1_
    e02 = (big_a**2 + l1**2 + c2**2 + 2 * big_a * l1 * c1_ + 2 * big_a * c2 * c12
           + 2 * l1 * c2 * c2_)
    e12 = d**2 + c2**2 + 2 * d * c2 * c2_
    a = p.I0 + p.I1 + p.I2 + (m0 * m1 * e01 + m0 * m2 * e02 + m1 * m2 * e12) / mt
    b1 = p.I1 + p.I2 + (
        m0 * m1 * (c1**2 + big_a * c1 * c1_)
        + m0 * m2 * (l1**2 + c2**2 + 2 * l1 * c2 * c2_ + big_a * l1 * c1_ + big_a * c2 * c12)
        + m1 * m2 * e12
    ) / mt
    b2 = p.I2 + (
        m0 * m2 * (c2**2 + l1 * c2 * c2_ + big_a * c2 * c12) + m1 * m2 * (c2**2 + d * c2 * c2_)
    ) / mt
    return a, b1, b2


def coefficients_numeric(p: PlanarArm, theta: np.ndarray) -> tuple[float, float, float]:
    """The same a, b1, b2 straight from the definition (CoM-relative positions, numerical
    θ-derivatives by central differences): a check of the hand-expanded formulas."""

    def coms(th: np.ndarray) -> np.ndarray:
        u1 = np.array([np.cos(th[0]), np.sin(th[0])])
        u12 = np.array([np.cos(th[0] + th[1]), np.sin(th[0] + th[1])])
        a0 = np.array([p.a0x, p.a0y])
        r = np.array([np.zeros(2), a0 + p.c1 * u1, a0 + p.l1 * u1 + p.c2 * u12])
        m = np.array([p.m0, p.m1, p.m2])
        return r - (m @ r) / m.sum()

    th = np.asarray(theta, float)
    m = np.array([p.m0, p.m1, p.m2])
    rho = coms(th)
    a = p.I0 + p.I1 + p.I2 + float(m @ np.sum(rho * rho, axis=1))
    h = 1e-6
    b = []
    for k, own in ((0, p.I1 + p.I2), (1, p.I2)):
        dth = np.zeros(2)
        dth[k] = h
        drho = (coms(th + dth) - coms(th - dth)) / (2 * h)
        cross = rho[:, 0] * drho[:, 1] - rho[:, 1] * drho[:, 0]
        b.append(own + float(m @ cross))
    return a, b[0], b[1]


def quintic(tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """s = 10τ³ − 15τ⁴ + 6τ⁵ and ds/dτ on τ clamped to [0, 1]."""
    tau = np.clip(np.asarray(tau, float), 0.0, 1.0)
    return tau**3 * (10 - 15 * tau + 6 * tau**2), 30 * tau**2 * (1 - tau) ** 2


@dataclass(frozen=True)
class JointLoop:
    """θ(t): quintic from each waypoint to the next (rows of `waypoints`), `step` s each."""

    waypoints: np.ndarray
    step: float

    @property
    def duration(self) -> float:
        return self.step * (len(self.waypoints) - 1)

    def _piece(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t = np.asarray(t, float)
        k = np.clip((t // self.step).astype(int), 0, len(self.waypoints) - 2)
        s, ds = quintic((t - k * self.step) / self.step)
        return k, s, ds

    def theta(self, t: np.ndarray) -> np.ndarray:
        k, s, _ = self._piece(t)
        w = self.waypoints
        return w[k] + s[..., None] * (w[k + 1] - w[k])

    def rate(self, t: np.ndarray) -> np.ndarray:
        k, _, ds = self._piece(t)
        w = self.waypoints
        return (ds / self.step)[..., None] * (w[k + 1] - w[k])


def base_rate(p: PlanarArm, theta: np.ndarray, rate: np.ndarray) -> np.ndarray:
    a, b1, b2 = coefficients(p, theta)
    rate = np.asarray(rate, float)
    return -(b1 * rate[..., 0] + b2 * rate[..., 1]) / a


def base_angle(p: PlanarArm, loop: JointLoop, times: np.ndarray) -> np.ndarray:
    """φ(t) − φ(0) at `times` (sorted, in [0, duration]): φ̇(t) integrated along the planned
    θ(t) with solve_ivp, one segment at a time (so that no step straddles a waypoint)."""
    times = np.asarray(times, float)
    out = np.empty_like(times)
    phi0 = 0.0
    for k in range(len(loop.waypoints) - 1):
        t0, t1 = k * loop.step, (k + 1) * loop.step
        last = k == len(loop.waypoints) - 2
        mask = (times >= t0) & (last | (times < t1))
        seg_t = np.minimum(times[mask], t1)  # after the end, θ̇ = 0 and φ stays put
        t_eval = np.unique(np.append(seg_t, t1))

        def rhs(t: float, _y: np.ndarray) -> np.ndarray:
            return np.atleast_1d(base_rate(p, loop.theta(t), loop.rate(t)))

        sol = solve_ivp(rhs, (t0, t1), [phi0], method="DOP853", t_eval=t_eval, rtol=1e-12,
                        atol=1e-14)
        assert sol.success, sol.message
        out[mask] = sol.y[0, np.searchsorted(t_eval, seg_t)]
        phi0 = float(sol.y[0, -1])
    return out


def loop_rotation_geometric(p: PlanarArm, waypoints: np.ndarray) -> float:
    """Net φ over the polygon through `waypoints`, as the line integral of −(b·dθ)/a along
    each straight edge (independent of the time scaling): a second, time-free oracle."""
    total = 0.0
    for w0, w1 in zip(waypoints[:-1], waypoints[1:], strict=True):
        dw = w1 - w0

        def f(s: float, w0: np.ndarray = w0, dw: np.ndarray = dw) -> float:
            return float(base_rate(p, w0 + s * dw, dw))

        val, _err = quad(f, 0.0, 1.0, epsabs=1e-15, epsrel=1e-13, limit=200)
        total += val
    return total


def base_angle_geometric(p: PlanarArm, loop: JointLoop, times: np.ndarray) -> np.ndarray:
    """φ(t) − φ(0) without time integration: the line integral of −(b·dθ)/a along the
    straight joint-space edges up to θ(t) (φ does not depend on how fast the path is run)."""
    w = loop.waypoints
    ends = np.concatenate([[0.0], np.cumsum([loop_rotation_geometric(p, w[k:k + 2])
                                              for k in range(len(w) - 1)])])
    out = []
    for t in np.asarray(times, float):
        k = int(min(max(t // loop.step, 0), len(w) - 2))
        s = float(quintic((t - k * loop.step) / loop.step)[0])
        dw = w[k + 1] - w[k]

        def f(u: float, w0: np.ndarray = w[k], dw: np.ndarray = dw) -> float:
            return float(base_rate(p, w0 + u * dw, dw))

        val = quad(f, 0.0, s, epsabs=1e-15, epsrel=1e-13, limit=200)[0] if s > 0 else 0.0
        out.append(ends[k] + val)
    return np.array(out)
