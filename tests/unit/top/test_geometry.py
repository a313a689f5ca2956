"""services.geometry: the group laws of unit quaternions and rotation matrices, the
conversions against Pinocchio, and the vectorised forms against the scalar ones (property
tests, as viser tests its Lie groups)."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from services import geometry as g

# Half turns about the axes and the diagonal: the branches of matrix_to_quaternion with a
# non-positive trace, where a naive formula divides by ~0.
HALF_TURNS = [(1.0, 0.0, 0.0, 0.0), (0.0, 1.0, 0.0, 0.0), (0.0, 0.0, 1.0, 0.0),
              (0.57735026918962573, 0.57735026918962573, 0.57735026918962573, 0.0)]


def _unit(v) -> np.ndarray:
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


coefficient = st.floats(-1.0, 1.0, allow_nan=False)
quaternions = st.tuples(coefficient, coefficient, coefficient, coefficient).filter(
    lambda v: np.linalg.norm(v) > 1e-3).map(_unit)
axes = st.tuples(coefficient, coefficient, coefficient).filter(
    lambda v: np.linalg.norm(v) > 1e-3).map(_unit)
angles = st.floats(0.0, math.pi)
vectors = st.tuples(*[st.floats(-10.0, 10.0)] * 3).map(np.array)
batches = st.lists(quaternions, min_size=1, max_size=8).map(np.array)
roll_yaw = st.floats(-math.pi + 1e-6, math.pi - 1e-6)
pitch_away_from_lock = st.floats(-math.pi / 2 + 1e-3, math.pi / 2 - 1e-3)
# No deadline: these machines are shared, and a slow example is no wrong one.
calm = settings(deadline=None)


def _wrapped(a) -> np.ndarray:
    """An angle difference brought into (−π, π] (−π and π are the same yaw)."""
    return np.angle(np.exp(1j * np.asarray(a)))


def _pin_quaternion(q: np.ndarray) -> pin.Quaternion:
    x, y, z, w = q
    return pin.Quaternion(w, x, y, z)


# ---- the group laws


def test_identity_is_the_identity():
    assert np.array_equal(g.quaternion_to_matrix(g.IDENTITY), np.eye(3))
    assert g.matrix_to_quaternion(np.eye(3)) == list(g.IDENTITY)
    assert g.rotation_angle(np.eye(3)) == 0.0


@calm
@given(quaternions)
def test_identity_is_neutral(q):
    assert np.allclose(g.multiply(g.IDENTITY, q), q, atol=1e-15)
    assert np.allclose(g.multiply(q, g.IDENTITY), q, atol=1e-15)


@calm
@given(quaternions)
def test_conjugate_is_the_inverse(q):
    assert np.allclose(g.multiply(q, g.conjugate(q)), g.IDENTITY, atol=1e-15)
    assert np.allclose(g.multiply(g.conjugate(q), q), g.IDENTITY, atol=1e-15)
    assert np.allclose(g.quaternion_to_matrix(g.conjugate(q)), g.quaternion_to_matrix(q).T, atol=1e-15)


@calm
@given(quaternions, quaternions, quaternions)
def test_product_is_associative(a, b, c):
    assert np.allclose(g.multiply(g.multiply(a, b), c), g.multiply(a, g.multiply(b, c)), atol=1e-14)


@calm
@given(quaternions, quaternions)
def test_matrix_of_a_product_is_the_product_of_matrices(a, b):
    assert np.allclose(g.quaternion_to_matrix(g.multiply(a, b)),
                       g.quaternion_to_matrix(a) @ g.quaternion_to_matrix(b), atol=1e-14)


@calm
@given(quaternions)
def test_matrix_is_a_rotation(q):
    r = g.quaternion_to_matrix(q)
    assert np.allclose(r @ r.T, np.eye(3), atol=1e-14)
    assert np.linalg.det(r) > 0


@calm
@given(quaternions, vectors)
def test_rotate_is_the_matrix_times_the_vector(q, v):
    assert np.allclose(g.rotate(q, v), g.quaternion_to_matrix(q) @ v, atol=1e-12)


@given(batches, vectors)
def test_rotate_rows_is_rotate_of_each_row_bit_for_bit(qs, v):
    got = g.rotate_rows(qs, v)
    assert got.shape == (len(qs), 3)
    assert got.tobytes() == np.array([g.rotate(q, v) for q in qs]).tobytes()


# ---- quaternion <-> matrix


@calm
@given(quaternions)
@example(np.array(g.IDENTITY))
@example(np.array(HALF_TURNS[0]))
@example(np.array(HALF_TURNS[1]))
@example(np.array(HALF_TURNS[2]))
@example(np.array(HALF_TURNS[3]))
def test_round_trips_and_q_is_minus_q(q):
    r = g.quaternion_to_matrix(q)
    back = np.array(g.matrix_to_quaternion(r))
    assert back[3] >= 0.0 and abs(np.linalg.norm(back) - 1.0) < 1e-15
    assert np.allclose(back, q, atol=1e-14) or np.allclose(back, -q, atol=1e-14)  # w ≥ 0 of the two
    assert np.allclose(g.quaternion_to_matrix(back), r, atol=1e-14)
    assert np.array_equal(g.quaternion_to_matrix(-q), r)


@calm
@given(quaternions)
@example(np.array(HALF_TURNS[0]))
@example(np.array(HALF_TURNS[1]))
@example(np.array(HALF_TURNS[2]))
@example(np.array(HALF_TURNS[3]))
def test_conversions_equal_pinocchios_bit_for_bit(q):
    """What the docstrings claim: the states' quaternions did not change by one bit when the
    conversion moved out of Pinocchio."""
    r = _pin_quaternion(q).toRotationMatrix()
    assert np.array_equal(g.quaternion_to_matrix(q), r)
    p = pin.Quaternion(r)
    p.normalize()
    expected = p.coeffs().tolist()
    if expected[3] < 0:
        expected = [-c for c in expected]
    assert g.matrix_to_quaternion(r) == expected


def test_conversions_equal_pinocchios_on_many_rotations():
    """The same, on enough rotations for the last-bit differences of another operation order
    to show (a few percent of random matrices have one)."""
    rng = np.random.default_rng(9)
    for q in rng.normal(size=(3000, 4)):
        q = _unit(q)
        r = _pin_quaternion(q).toRotationMatrix()
        assert np.array_equal(g.quaternion_to_matrix(q), r)
        p = pin.Quaternion(r)
        p.normalize()
        expected = p.coeffs().tolist()
        assert g.matrix_to_quaternion(r) == (expected if expected[3] >= 0 else [-c for c in expected])


@calm
@given(quaternions)
def test_wxyz_is_the_same_quaternion_reordered(q):
    w = g.to_wxyz(q)
    assert w.tolist() == [q[3], q[0], q[1], q[2]]
    assert np.array_equal(g.from_wxyz(w), q)
    m = g.matrix_to_wxyz(g.quaternion_to_matrix(q))
    assert np.allclose(m, w, atol=1e-14) or np.allclose(m, -w, atol=1e-14)
    assert np.allclose(pin.Quaternion(*m).toRotationMatrix(), g.quaternion_to_matrix(q), atol=1e-14)


# ---- rotation angles


@calm
@given(axes, angles)
@example(np.array([0.0, 0.0, 1.0]), 1e-9)
@example(np.array([1.0, 0.0, 0.0]), math.pi)
@example(_unit([1.0, 2.0, 3.0]), math.pi - 1e-9)
def test_rotation_angle_is_the_norm_of_log3(axis, angle):
    r = pin.exp3(angle * axis)
    assert math.isclose(g.rotation_angle(r), float(np.linalg.norm(pin.log3(r))), rel_tol=1e-9,
                        abs_tol=1e-12)
    assert math.isclose(g.rotation_angle(r), angle, rel_tol=1e-9, abs_tol=1e-12)


@calm
@given(quaternions, quaternions)
def test_quaternion_angle_is_the_angle_between_matrices(a, b):
    expected = g.rotation_angle(g.quaternion_to_matrix(a).T @ g.quaternion_to_matrix(b))
    assert math.isclose(g.quaternion_angle(a, b), expected, abs_tol=1e-12)
    assert math.isclose(g.quaternion_angle(b, a), expected, abs_tol=1e-12)
    assert math.isclose(g.quaternion_angle(a, -b), expected, abs_tol=1e-12)  # q and −q alike
    assert math.isclose(g.quaternion_angle(a, b), _pin_quaternion(a).angularDistance(_pin_quaternion(b)),
                        abs_tol=1e-7)  # Pinocchio's acos form holds ~1e-8 near 0


@calm
@given(quaternions, axes, st.floats(1e-10, 1e-4))
def test_quaternion_angle_is_accurate_for_small_turns(q, axis, angle):
    turned = g.multiply(q, g.matrix_to_quaternion(pin.exp3(angle * axis)))
    assert math.isclose(g.quaternion_angle(q, turned), angle, rel_tol=1e-6, abs_tol=1e-15)


# ---- roll, pitch, yaw


@calm
@given(roll_yaw, pitch_away_from_lock, roll_yaw)
def test_rpy_round_trip_away_from_gimbal_lock(roll, pitch, yaw):
    r = g.rpy_to_matrix((roll, pitch, yaw))
    assert np.allclose(r, pin.rpy.rpyToMatrix(roll, pitch, yaw), atol=1e-15)
    assert np.allclose(_wrapped(g.matrix_to_rpy(r) - (roll, pitch, yaw)), 0.0, atol=1e-9)
    assert np.allclose(_wrapped(g.matrix_to_rpy(r) - pin.rpy.matrixToRpy(r)), 0.0, atol=1e-9)


@calm
@given(quaternions)
@example(_unit([0.0, 1.0, 0.0, 1.0]))  # pitch +π/2: gimbal lock
@example(_unit([0.3, -1.0, 0.2, 1.0]))
@example(_unit([0.0, -1.0, 0.0, 1.0]))  # pitch −π/2
def test_rpy_gives_back_every_matrix(q):
    """Even at gimbal lock, where the angles are not unique, they are a decomposition of R."""
    r = g.quaternion_to_matrix(q)
    rpy = g.matrix_to_rpy(r)
    assert abs(rpy[1]) <= math.pi / 2
    assert np.allclose(g.rpy_to_matrix(rpy), r, atol=1e-12)


# ---- the vectorised forms are the scalar ones


@calm
@given(batches)
def test_vectorised_forms_equal_the_scalar_ones(qs):
    rs = g.quaternion_to_matrix(qs)
    assert rs.shape == (len(qs), 3, 3)
    for q, r in zip(qs, rs, strict=True):
        assert np.array_equal(r, g.quaternion_to_matrix(q))
    assert np.array_equal(g.matrix_to_rpy(rs), np.array([g.matrix_to_rpy(r) for r in rs]))
    assert np.array_equal(g.rotation_angle(rs), np.array([g.rotation_angle(r) for r in rs]))
    q0 = qs[0]
    assert np.array_equal(g.multiply(q0, qs), np.array([g.multiply(q0, q) for q in qs]))
    assert np.array_equal(g.quaternion_angle(q0, qs), np.array([g.quaternion_angle(q0, q) for q in qs]))
    assert np.array_equal(g.to_wxyz(qs), np.array([g.to_wxyz(q) for q in qs]))


@calm
@given(batches)
@example(np.array([[0.0, 0.0, 1.0, 0.0], [0.0, math.sqrt(0.5), 0.0, math.sqrt(0.5)]]))  # gimbal lock
def test_relative_rpy_is_the_rpy_of_the_relative_matrix(qs):
    r0 = g.quaternion_to_matrix(qs[0])
    expected = np.array([g.matrix_to_rpy(r0.T @ g.quaternion_to_matrix(q)) for q in qs])
    rpy = g.relative_rpy(qs[0], qs)
    # At gimbal lock (pitch ±90°) only roll ∓ yaw is defined: there the matrices below say it.
    away = np.abs(np.cos(expected[:, 1])) > 1e-6
    assert np.allclose(_wrapped(rpy - expected)[away], 0.0, atol=1e-7)
    assert np.allclose(rpy[0], 0.0, atol=1e-7)
    for q, angles_ in zip(qs, rpy, strict=True):  # the angles rebuild R0ᵀ R
        assert np.allclose(g.rpy_to_matrix(angles_), r0.T @ g.quaternion_to_matrix(q), atol=1e-12)


@pytest.mark.system
def test_the_module_needs_numpy_only():
    """The bottom layer: importing it pulls in neither Pinocchio nor Zenoh."""
    code = ("import sys, services.geometry; "
            "print([m for m in ('pinocchio', 'zenoh', 'pydantic') if m in sys.modules])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
