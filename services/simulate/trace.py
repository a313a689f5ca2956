"""The per-state numbers a user plots, collected from the state stream as numpy arrays."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from services.geometry import matrix_to_rpy, quaternion_to_matrix, rotation_angle
from services.messages import Clearance, RobotState


@dataclass
class Trace:
    joint_names: tuple[str, ...]
    t: list[float] = field(default_factory=list)
    q: list[list[float]] = field(default_factory=list)
    base_position: list[list[float]] = field(default_factory=list)
    base_quaternion: list[list[float]] = field(default_factory=list)
    ee: list[list[float]] = field(default_factory=list)
    ee_ref: list[list[float]] = field(default_factory=list)
    com: list[list[float]] = field(default_factory=list)
    err_pos: list[float] = field(default_factory=list)
    err_rot: list[float] = field(default_factory=list)
    sigma: list[float] = field(default_factory=list)
    segment: list[str] = field(default_factory=list)
    tau: list[list[float]] = field(default_factory=list)
    clearance_t: list[float] = field(default_factory=list)
    clearance: list[float] = field(default_factory=list)
    wheel_rates: list[list[float]] = field(default_factory=list)  # a robot with wheels
    wheel_torques: list[list[float]] = field(default_factory=list)
    attitude_error: list[float] = field(default_factory=list)  # nan while the control is off

    def add(self, s: RobotState) -> None:
        self.t.append(s.t)
        self.q.append(s.q)
        self.base_position.append(s.base.position)
        self.base_quaternion.append(s.base.quaternion)
        self.ee.append(s.ee.position)
        self.ee_ref.append(s.ee_ref.position)
        self.com.append(s.com)
        self.err_pos.append(s.err_pos)
        self.err_rot.append(s.err_rot)
        self.sigma.append(s.sigma_min)
        self.segment.append(s.segment)
        self.tau.append(s.tau)
        if s.wheels:
            self.wheel_rates.append(s.wheel_rates)
            self.wheel_torques.append(s.wheel_torques)
            self.attitude_error.append(np.nan if s.attitude_error is None else s.attitude_error)

    def add_numbers(self, rows: list[np.ndarray], layout: dict[str, slice],
                    segments: list[str]) -> None:
        """`add` for each of a flight's states given as the compiled loop's numbers (rows laid
        out as Simulation.layout) and their segments' labels, all at once at the flight's end:
        the same lists `add` makes of the RobotStates built from those numbers."""
        if not rows:
            return
        a = np.vstack(rows)

        def column(name: str) -> list[float]:
            return a[:, layout[name]][:, 0].tolist()

        def columns(name: str) -> list[list[float]]:
            return a[:, layout[name]].tolist()

        self.t += column("t")
        self.q += columns("q")
        self.base_position += columns("base_position")
        self.base_quaternion += columns("base_quaternion")
        self.ee += columns("ee_position")
        self.ee_ref += columns("ref_position")
        self.com += columns("com")
        self.err_pos += column("err_pos")
        self.err_rot += column("err_rot")
        self.sigma += column("sigma_min")
        self.segment += segments
        self.tau += columns("tau")
        if "wheels" in layout and layout["wheels"].stop > layout["wheels"].start:
            self.wheel_rates += columns("wheel_rates")
            self.wheel_torques += columns("wheel_torques")
            on = a[:, layout["attitude_control"]][:, 0] > 0.0
            self.attitude_error += np.where(on, a[:, layout["attitude_error"]][:, 0], np.nan).tolist()

    def add_clearance(self, c: Clearance) -> None:
        self.clearance_t.append(c.t)
        self.clearance.append(c.min_distance)

    def arrays(self) -> dict[str, np.ndarray]:
        """t, q (N×n), base_xyz (N×3, change from start), base_rotation (N×3×3), base_rpy
        (N×3 rad, attitude change R₀ᵀR as roll-pitch-yaw), base_angle (N, rad), ee, ee_ref,
        com, err_pos, err_rot."""
        rotations = quaternion_to_matrix(self.base_quaternion)
        rel = rotations[0].T @ rotations
        return {
            "t": np.array(self.t),
            "q": np.array(self.q),
            "base_xyz": np.array(self.base_position) - np.array(self.base_position[0]),
            "base_rotation": rotations,
            "base_rpy": matrix_to_rpy(rel),
            "base_angle": rotation_angle(rel),
            "ee": np.array(self.ee),
            "ee_ref": np.array(self.ee_ref),
            "com": np.array(self.com),
            "err_pos": np.array(self.err_pos),
            "err_rot": np.array(self.err_rot),
            "sigma": np.array(self.sigma),
            "tau": np.array(self.tau) if self.tau and all(self.tau) else np.zeros((len(self.t), 0)),
            "wheel_rates": np.array(self.wheel_rates),
            "wheel_torques": np.array(self.wheel_torques),
            "attitude_error": np.array(self.attitude_error),
        }
