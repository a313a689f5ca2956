"""Random free-floating robots (serial chains of revolute joints) as URDF, for property tests."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
from hypothesis import strategies as st


def _inertia(rng: np.random.Generator, mass: float, size: float) -> np.ndarray:
    # A random box's inertia, rotated: positive definite and physical (triangle inequality).
    dims = rng.uniform(0.2, 1.0, 3) * size
    i = np.diag([dims[1] ** 2 + dims[2] ** 2, dims[0] ** 2 + dims[2] ** 2,
                 dims[0] ** 2 + dims[1] ** 2]) * mass / 12
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return q @ i @ q.T


def urdf_text(seed: int, joints: int) -> str:
    rng = np.random.default_rng(seed)
    out = ['<?xml version="1.0"?>', '<robot name="random">']

    def link(name: str, mass: float, size: float, com: np.ndarray) -> None:
        i = _inertia(rng, mass, size)
        out.append(
            f'<link name="{name}"><inertial><origin xyz="{com[0]} {com[1]} {com[2]}" rpy="0 0 0"/>'
            f'<mass value="{mass}"/><inertia ixx="{i[0, 0]}" ixy="{i[0, 1]}" ixz="{i[0, 2]}" '
            f'iyy="{i[1, 1]}" iyz="{i[1, 2]}" izz="{i[2, 2]}"/></inertial>'
            f'<collision><geometry><sphere radius="0.05"/></geometry></collision></link>')

    link("base", float(rng.uniform(50, 800)), 1.5, rng.normal(size=3) * 0.05)
    parent = "base"
    for j in range(joints):
        name = f"l{j + 1}"
        link(name, float(rng.uniform(1, 20)), 0.5, rng.normal(size=3) * 0.2)
        xyz = rng.normal(size=3) * 0.4
        rpy = rng.uniform(-np.pi, np.pi, 3)
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        out.append(
            f'<joint name="j{j + 1}" type="revolute"><parent link="{parent}"/><child link="{name}"/>'
            f'<origin xyz="{xyz[0]} {xyz[1]} {xyz[2]}" rpy="{rpy[0]} {rpy[1]} {rpy[2]}"/>'
            f'<axis xyz="{axis[0]} {axis[1]} {axis[2]}"/>'
            f'<limit lower="-6.3" upper="6.3" velocity="5" effort="10"/></joint>')
        parent = name
    out.append('<link name="probe"/>')
    tip = rng.normal(size=3) * 0.3
    out.append(f'<joint name="probe_mount" type="fixed"><parent link="{parent}"/><child link="probe"/>'
               f'<origin xyz="{tip[0]} {tip[1]} {tip[2]}" rpy="0.3 -0.2 0.1"/></joint>')
    out.append("</robot>")
    return "\n".join(out)


def write(tmp: Path, seed: int, joints: int) -> Path:
    p = tmp / f"random_{seed}_{joints}.urdf"
    p.write_text(urdf_text(seed, joints))
    return p


robots = st.tuples(st.integers(0, 2**31 - 1), st.integers(1, 8))


def posed(tmp: Path, seed: int, joints: int) -> tuple[Path, np.ndarray, pin.SE3]:
    """A random robot of at least 6 joints written to `tmp`, a random start θ0 for it, and its
    probe's placement there (base at the identity)."""
    from services.robot import load_robot

    urdf = write(tmp, seed, max(joints, 6))
    q0 = np.random.default_rng(seed).uniform(-1.0, 1.0, max(joints, 6))
    rob = load_robot(urdf)
    m, d = rob.model, rob.model.createData()
    pin.framesForwardKinematics(m, d, rob.configuration(pin.SE3.Identity(), q0))
    return urdf, q0, d.oMf[rob.ee_frame_id]
