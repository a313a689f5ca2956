"""Free-floating kinematics: eq. (7)-(10) against Pinocchio, zero momentum, J* by finite
differences, the Magnus step's order, and an independent numpy implementation."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from services.floating import FreeFloating, magnus4
from services.floating.spacedyn import SpaceDyn, skew
from services.robot import load_robot
from tests.support import random_robot

angles = st.lists(st.floats(-3.0, 3.0), min_size=6, max_size=6).map(np.array)
seeds = st.integers(0, 2**31 - 1)


def random_base(seed: int) -> pin.SE3:
    rng = np.random.default_rng(seed)
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    return pin.SE3(pin.Quaternion(*q).toRotationMatrix(), rng.normal(size=3))


@given(theta=angles, seed=seeds)
@settings(max_examples=30, deadline=None)
def test_eq10_jm_is_pinocchios_joint_jacobian(chaser, theta, seed):
    """J_m = [k_i × (p_e − p_i); k_i] from joint axes and positions equals the joint columns of
    Pinocchio's LOCAL_WORLD_ALIGNED probe Jacobian."""
    m, d = chaser.model, chaser.model.createData()
    q = chaser.configuration(random_base(seed), theta)
    pin.computeJointJacobians(m, d, q)
    pin.updateFramePlacements(m, d)
    j = pin.getFrameJacobian(m, d, chaser.ee_frame_id, pin.LOCAL_WORLD_ALIGNED)
    p_e = d.oMf[chaser.ee_frame_id].translation
    axes = {"JointModelRZ": 2, "JointModelRY": 1, "JointModelRX": 0}
    for i in range(chaser.n):
        o = d.oMi[i + 2]
        k = o.rotation[:, axes[m.joints[i + 2].shortname()]]
        assert np.allclose(j[:3, 6 + i], np.cross(k, p_e - o.translation), atol=1e-12)
        assert np.allclose(j[3:, 6 + i], k, atol=1e-12)


@given(seed=seeds, theta=angles)
@settings(max_examples=30, deadline=None)
def test_eq8_js_is_pinocchios_base_jacobian(chaser, seed, theta):
    """J_s = [E −[p_0e]×; 0 E] maps the base CoM's world velocities (v_0, ω_0); Pinocchio's base
    columns take the base-frame twist: J_s [v_0; ω_0] = J_b [Rᵀ v_0; Rᵀ ω_0]."""
    assert np.allclose(chaser.model.inertias[1].lever, 0.0)  # the carrier frame is its CoM
    m, d = chaser.model, chaser.model.createData()
    base = random_base(seed)
    q = chaser.configuration(base, theta)
    pin.computeJointJacobians(m, d, q)
    pin.updateFramePlacements(m, d)
    j = pin.getFrameJacobian(m, d, chaser.ee_frame_id, pin.LOCAL_WORLD_ALIGNED)
    p0e = d.oMf[chaser.ee_frame_id].translation - base.translation
    js = np.block([[np.eye(3), -skew(p0e)], [np.zeros((3, 3)), np.eye(3)]])
    rng = np.random.default_rng(seed)
    v0, w0 = rng.normal(size=3), rng.normal(size=3)
    r = base.rotation
    assert np.allclose(js @ np.r_[v0, w0], j[:, :6] @ np.r_[r.T @ v0, r.T @ w0], atol=1e-12)


def _crba_momentum(robot, base, theta, base_twist, rates) -> np.ndarray:
    """System momentum by another algorithm: the first six rows of M(q) v (CRBA)."""
    m, d = robot.model, robot.model.createData()
    mass = pin.crba(m, d, robot.configuration(base, theta))
    mass = np.triu(mass) + np.triu(mass, 1).T
    return mass[:6] @ np.r_[base_twist, rates]


@given(theta=angles, rates=angles, seed=seeds)
@settings(max_examples=40, deadline=None)
def test_base_map_gives_zero_momentum(chaser, theta, rates, seed):
    assume(np.abs(rates).max() > 0.1)
    ff = FreeFloating(chaser)
    vb = ff.base_map(theta) @ rates
    assert np.allclose(ff.base_twist(theta, rates), vb, atol=1e-13)
    h = _crba_momentum(chaser, random_base(seed), theta, vb, rates)
    assert np.abs(h).max() < 1e-11
    assert np.abs(ff.momentum(random_base(seed), theta, vb, rates)).max() < 1e-11
    # Non-trivial: a zero base twist would leave momentum.
    assert np.abs(_crba_momentum(chaser, random_base(seed), theta, 0 * vb, rates)).max() > 1e-3


def _probe_pose(robot, q) -> pin.SE3:
    m, d = robot.model, robot.model.createData()
    pin.framesForwardKinematics(m, d, q)
    return d.oMf[robot.ee_frame_id]


@given(theta=angles, rates=angles, seed=seeds)
@settings(max_examples=30, deadline=None)
def test_generalized_jacobian_by_finite_differences(chaser, theta, rates, seed):
    """Move the joints by ε θ̇ and the base by ε G θ̇: the probe moves by ε J* θ̇ (world axes)."""
    ff = FreeFloating(chaser)
    ev = ff.evaluate(theta)
    base = random_base(seed)
    q = chaser.configuration(base, theta)
    v = np.r_[ev.base_map @ rates, rates]
    eps = 1e-6
    a = _probe_pose(chaser, pin.integrate(chaser.model, q, -eps * v))
    b = _probe_pose(chaser, pin.integrate(chaser.model, q, eps * v))
    lin = (b.translation - a.translation) / (2 * eps)
    ang = pin.log3(b.rotation @ a.rotation.T) / (2 * eps)
    r = base.rotation
    xdot = ev.jacobian @ rates  # base-frame axes
    assert np.allclose(r @ xdot[:3], lin, atol=1e-6)
    assert np.allclose(r @ xdot[3:], ang, atol=1e-6)


@given(theta=angles, seed=seeds)
@settings(max_examples=20, deadline=None)
def test_pinocchio_path_matches_the_numpy_equations(chaser, theta, seed):
    ff, sd = FreeFloating(chaser), SpaceDyn(chaser)
    a, b = ff.evaluate(theta), sd.evaluate(theta)
    assert np.allclose(a.base_map, b.base_map, atol=1e-12)
    assert np.allclose(a.jacobian, b.jacobian, atol=1e-12)
    assert np.allclose(a.ee_position, b.ee_position, atol=1e-12)
    assert np.allclose(a.ee_rotation, b.ee_rotation, atol=1e-12)
    assert np.allclose(a.com, b.com, atol=1e-12)


@given(robot=random_robot.robots, seed=seeds)
@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
def test_random_robots(tmp_path: Path, robot, seed):
    """Any serial chain: zero momentum (CRBA), J* by finite differences, numpy agreement."""
    rob = load_robot(random_robot.write(tmp_path, *robot))
    rng = np.random.default_rng(seed)
    theta, rates = rng.uniform(-3, 3, rob.n), rng.normal(size=rob.n)
    ff, sd = FreeFloating(rob), SpaceDyn(rob)
    ev = ff.evaluate(theta)
    vb = ev.base_map @ rates
    base = random_base(seed)
    scale = 1.0 + np.abs(rates).max()
    assert np.abs(_crba_momentum(rob, base, theta, vb, rates)).max() < 1e-10 * scale * 100
    ref = sd.evaluate(theta)
    assert np.allclose(ev.base_map, ref.base_map, atol=1e-10)
    assert np.allclose(ev.jacobian, ref.jacobian, atol=1e-10)
    q = rob.configuration(base, theta)
    v = np.r_[vb, rates]
    eps = 1e-6
    a = _probe_pose(rob, pin.integrate(rob.model, q, -eps * v))
    b = _probe_pose(rob, pin.integrate(rob.model, q, eps * v))
    assert np.allclose(base.rotation @ (ev.jacobian @ rates)[:3],
                       (b.translation - a.translation) / (2 * eps), atol=1e-6 * scale)


def test_magnus_bracket_is_the_se3_bracket():
    rng = np.random.default_rng(0)
    for _ in range(20):
        a, b = rng.normal(size=6), rng.normal(size=6)
        br = pin.Motion(a).cross(pin.Motion(b)).vector
        xi = magnus4(a, np.zeros(6), b, 1.0)
        assert np.allclose(xi - (a + b) / 6, br / 12, atol=1e-15)


def _base_after(ff: FreeFloating, theta0, rates, duration: float, steps: int) -> pin.SE3:
    x = pin.SE3.Identity()
    dt = duration / steps
    for k in range(steps):
        a, b = theta0 + k * dt * rates, theta0 + (k + 1) * dt * rates
        x = x * pin.exp6(magnus4(ff.base_map(a) @ rates, ff.base_map(0.5 * (a + b)) @ rates,
                                 ff.base_map(b) @ rates, dt))
    return x


def test_magnus_step_is_fourth_order(chaser):
    """Global error ∝ dt⁴: halving the step divides the error by about 16."""
    ff = FreeFloating(chaser)
    theta0 = np.radians([175, -40, -120, 0, 240, 5])
    rates = np.array([0.3, -0.35, 0.35, 0.3, -0.3, 0.35])
    exact = _base_after(ff, theta0, rates, 4.0, 4096)
    errors = []
    for steps in (8, 16, 32):
        x = _base_after(ff, theta0, rates, 4.0, steps)
        errors.append(np.linalg.norm(pin.log6(exact.inverse() * x).vector))
    ratios = [errors[0] / errors[1], errors[1] / errors[2]]
    assert all(12 < r < 20 for r in ratios), (errors, ratios)
    assert errors[0] > 1e-9  # the motion is large enough to measure anything


def test_momentum_of_a_spinning_base_is_not_zero(chaser):
    """The momentum check itself can fail: a base twist alone carries momentum."""
    ff = FreeFloating(chaser)
    h = ff.momentum(pin.SE3.Identity(), np.zeros(6), np.array([0, 0, 0, 0, 0, 0.1]), np.zeros(6))
    assert abs(h[5]) > 1.0


@pytest.mark.parametrize("theta", [np.radians([175, -40, -120, 0, 240, 5])])
def test_paper_configuration_is_well_conditioned(chaser, theta):
    s = np.linalg.svd(FreeFloating(chaser).evaluate(theta).jacobian, compute_uv=False)
    assert s[-1] > 0.1
