"""The paper's equations (1)-(10) in plain numpy, SpaceDyn style: an independent second
implementation of the free-floating kinematics, used as the oracle in tests and as the
baseline in bench/. It reads only the robot's parameters (joint placements, axes, inertias)
from the Pinocchio model and computes everything else itself.

With the base frame's origin p_0 and world-frame base velocities (v_0, ω_0):
  link i frame (R_i, p_i) by recursion, joint axis k_i = R_i a_i, CoM r_i = p_i + R_i c_i,
  v_i = v_0 + ω_0 × (r_i − p_0) + Σ_{k ≤ i} k_k × (r_i − p_k) θ̇_k        (eq. 3)
  ω_i = ω_0 + Σ_{k ≤ i} k_k θ̇_k                                          (eq. 5)
  P = Σ m_i v_i,  L = Σ (I_i ω_i + m_i r_i × v_i)  (about the world origin) = H_b [v_0; ω_0] + H_m θ̇
  zero momentum: [v_0; ω_0] = −H_b⁻¹ H_m θ̇
  ẋ_e = J_s [v_0; ω_0] + J_m θ̇ (eq. 7), J_s = [E  −[p_e − p_0]×; 0  E] (eq. 8),
  J_m = [k_i × (p_e − p_i); k_i] (eq. 10), so J* = J_m − J_s H_b⁻¹ H_m.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from services.robot import Robot

from .maps import Evaluation


def skew(v: np.ndarray) -> np.ndarray:
    """[v]× of eq. (9)."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def _rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rodrigues' formula, written out (not Pinocchio's exp3)."""
    k = skew(axis)
    return np.eye(3) + np.sin(angle) * k + (1.0 - np.cos(angle)) * (k @ k)


_AXES = {"JointModelRX": (1.0, 0.0, 0.0), "JointModelRY": (0.0, 1.0, 0.0),
         "JointModelRZ": (0.0, 0.0, 1.0)}


@dataclass
class _Body:
    parent: int  # index in bodies (0 = base)
    r_place: np.ndarray
    p_place: np.ndarray
    axis: np.ndarray
    mass: float
    com: np.ndarray
    inertia: np.ndarray


class SpaceDyn:
    """Same interface as FreeFloating (base_map, base_twist, evaluate, momentum)."""

    def __init__(self, robot: Robot) -> None:
        m = robot.model
        self.robot = robot
        self.n = robot.n
        base = m.inertias[1]
        self.base = (base.mass, np.array(base.lever), np.array(base.inertia))
        self.bodies: list[_Body] = []
        for j in range(2, m.njoints):
            name = m.joints[j].shortname()
            if name in _AXES:
                axis = np.array(_AXES[name])
            elif name == "JointModelRevoluteUnaligned":
                axis = np.array(m.joints[j].extract().axis)
            else:
                raise ValueError(f"joint {m.names[j]!r}: only revolute joints are supported")
            inert = m.inertias[j]
            place = m.jointPlacements[j]
            self.bodies.append(_Body(m.parents[j] - 1, np.array(place.rotation),
                                     np.array(place.translation), axis, inert.mass,
                                     np.array(inert.lever), np.array(inert.inertia)))
        frame = m.frames[robot.ee_frame_id]
        self.ee_parent = frame.parentJoint - 1  # index in the body lists (0 = base)
        self.ee_r = np.array(frame.placement.rotation)
        self.ee_p = np.array(frame.placement.translation)

    def _kinematics(self, r0: np.ndarray, p0: np.ndarray, theta: np.ndarray):
        rot, pos = [r0], [p0]
        for i, b in enumerate(self.bodies):
            r = rot[b.parent] @ b.r_place
            pos.append(pos[b.parent] + rot[b.parent] @ b.p_place)
            rot.append(r @ _rotation(b.axis, theta[i]))
        # Joint axes in the world: the axis is the same before and after the joint's turn.
        axes = [rot[i + 1] @ b.axis for i, b in enumerate(self.bodies)]
        chains = [set() for _ in range(self.n + 1)]
        for i, b in enumerate(self.bodies):
            chains[i + 1] = chains[b.parent] | {i}
        return rot, pos, axes, chains

    def _momentum_matrices(self, r0: np.ndarray, p0: np.ndarray, theta: np.ndarray):
        rot, pos, axes, chains = self._kinematics(r0, p0, theta)
        n = self.n
        h = np.zeros((6, 6 + n))
        masses = [self.base[0]] + [b.mass for b in self.bodies]
        coms = [self.base[1]] + [b.com for b in self.bodies]
        inertias = [self.base[2]] + [b.inertia for b in self.bodies]
        com_total = np.zeros(3)
        for i in range(n + 1):
            r_i = pos[i] + rot[i] @ coms[i]
            com_total += masses[i] * r_i
            jv = np.zeros((3, 6 + n))
            jw = np.zeros((3, 6 + n))
            jv[:, :3] = np.eye(3)
            jv[:, 3:6] = -skew(r_i - p0)
            jw[:, 3:6] = np.eye(3)
            for k in chains[i]:
                jv[:, 6 + k] = np.cross(axes[k], r_i - pos[k + 1])
                jw[:, 6 + k] = axes[k]
            i_world = rot[i] @ inertias[i] @ rot[i].T
            h[:3] += masses[i] * jv
            h[3:] += i_world @ jw + masses[i] * skew(r_i) @ jv
        com_total /= sum(masses)
        return h, rot, pos, axes, chains, com_total

    def world_terms(self, r0: np.ndarray, p0: np.ndarray, theta: np.ndarray):
        """(H_b, H_m, J_s, J_m, p_e, R_e, CoM): the paper's matrices, world frame."""
        h, rot, pos, axes, chains, com = self._momentum_matrices(r0, p0, theta)
        r_e = rot[self.ee_parent] @ self.ee_r
        p_e = pos[self.ee_parent] + rot[self.ee_parent] @ self.ee_p
        js = np.eye(6)
        js[:3, 3:] = -skew(p_e - p0)
        jm = np.zeros((6, self.n))
        for k in chains[self.ee_parent]:
            jm[:3, k] = np.cross(axes[k], p_e - pos[k + 1])
            jm[3:, k] = axes[k]
        return h[:, :6], h[:, 6:], js, jm, p_e, r_e, com

    def base_map(self, theta: np.ndarray) -> np.ndarray:
        hb, hm, *_ = self.world_terms(np.eye(3), np.zeros(3), theta)
        return -np.linalg.solve(hb, hm)  # base at the identity: world = base frame

    def base_twist(self, theta: np.ndarray, rates: np.ndarray) -> np.ndarray:
        return self.base_map(theta) @ rates

    def evaluate(self, theta: np.ndarray) -> Evaluation:
        hb, hm, js, jm, p_e, r_e, com = self.world_terms(np.eye(3), np.zeros(3), theta)
        g = -np.linalg.solve(hb, hm)
        return Evaluation(g, jm + js @ g, p_e, r_e, com)

    def terms(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray, pin.SE3]:
        """FreeFloating.terms: (G, J*, probe placement); com() then gives the CoM."""
        ev = self.evaluate(theta)
        self._com = ev.com
        return ev.base_map, ev.jacobian, pin.SE3(ev.ee_rotation, ev.ee_position)

    def com(self) -> np.ndarray:
        return self._com.copy()

    def momentum(self, base: pin.SE3, theta: np.ndarray, base_twist: np.ndarray,
                 rates: np.ndarray) -> np.ndarray:
        """Momentum about the system CoM (world axes), like Pinocchio's centroidal momentum."""
        r0, p0 = np.array(base.rotation), np.array(base.translation)
        hb, hm, *_, com = self.world_terms(r0, p0, theta)
        v_world = np.concatenate([r0 @ base_twist[:3], r0 @ base_twist[3:]])
        h = hb @ v_world + hm @ rates
        return np.concatenate([h[:3], h[3:] - np.cross(com, h[:3])])
