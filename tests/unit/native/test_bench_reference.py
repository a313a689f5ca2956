"""bench/kinematics.py's reference evaluation, compiled (bench/reference, built here as the
bench builds it: the pin wheel, the core's flags, native/lu6.hpp): its centroidal map and the
probe's Jacobian are Pinocchio's Python results, float for float, and its A_b⁻¹ A_m LAPACK's
to round-off; the core's LU and Eigen's PartialPivLU give the very same floats."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from scipy.linalg.lapack import dgesv

from services.robot import load_robot

pytestmark = pytest.mark.slow  # the first run builds the extension (a minute or more)


@pytest.fixture(scope="module")
def reference():
    from bench.reference import load

    return load()


@pytest.mark.parametrize("name", ["chaser", "chaser-wheels"])
def test_the_compiled_reference_is_pinocchios_evaluation(reference, name: str) -> None:
    robot = load_robot(name)
    m, fid = robot.model, robot.ee_frame_id
    rng = np.random.default_rng(7)
    for _ in range(20):
        q = pin.neutral(m)
        q[:3] = rng.normal(size=3)
        q[3:7] = (lambda v: v / np.linalg.norm(v))(rng.normal(size=4))
        q[7:] = rng.uniform(-np.pi, np.pi, size=m.nq - 7)
        ref = reference.Reference(m, fid, q)
        a, j, x = ref.evaluate()
        d = m.createData()
        np.testing.assert_array_equal(a, pin.computeCentroidalMap(m, d, q))
        np.testing.assert_array_equal(j, pin.getFrameJacobian(m, d, fid, pin.LOCAL_WORLD_ALIGNED))
        _, _, expected, info = dgesv(a[:, :6], a[:, 6:])
        assert info == 0
        np.testing.assert_allclose(x, expected, rtol=1e-11, atol=1e-14)
        _, _, x_eigen = ref.evaluate(eigen=True)
        assert x.tobytes() == x_eigen.tobytes()  # lu6.hpp: Eigen's LU, float for float


def test_it_times_an_evaluation(reference) -> None:
    robot = load_robot("chaser")
    ref = reference.Reference(robot.model, robot.ee_frame_id, pin.neutral(robot.model))
    assert 0.0 < ref.seconds(100, 2) < float("inf")  # seconds per evaluation, measured


def test_bad_arguments_are_errors_not_crashes(reference) -> None:
    robot = load_robot("chaser")
    m = robot.model
    with pytest.raises(ValueError, match="frame"):
        reference.Reference(m, m.nframes, pin.neutral(m))
    with pytest.raises(ValueError, match="nq"):
        reference.Reference(m, robot.ee_frame_id, np.zeros(3))
    with pytest.raises(ValueError, match="at least 1"):
        reference.Reference(m, robot.ee_frame_id, pin.neutral(m)).seconds(0, 1)
