"""The simulator's base drift against an independent closed-form planar oracle.

A planar free-floating two-link arm runs a closed rectangle in joint space through the public
API (parse_mission → run_mission). Its base rotation φ(t) is compared with the hand-derived
zero-momentum law φ̇ = −(b1 θ̇1 + b2 θ̇2)/a of tests/support/planar_arm.py, which shares no code with
the project (numpy/scipy only), evaluated along the *planned* quintic θ(t).

Tolerances. The joint-space controller tracks the plan to round-off (measured ~4e-16 rad at
the samples), and between control steps the joints move on the same straight joint-space
edge the plan does; φ depends only on the path in θ-space, not on the time scaling, so the
simulator's only errors are its Magnus step (Simpson's rule here: O(dt⁴) ≈ 1e-12 · |φ⁽⁵⁾|
globally) and round-off. Measured against the time-free line-integral oracle: ~3e-15 rad.
The solve_ivp oracle (rtol 1e-12, atol 1e-14) is the coarser of the two: its error is
~rtol·max|φ| accumulated over the steps, measured ~1e-11 rad on the curve and ~2e-13 rad at
the end for the default arm, at most ~1.4e-10 rad on the curve over 40 random arms and loops
of the ranges below, and hypothesis has found arms where it reaches 1.7e-9, and 1.03e-8 on a
heavy arm whose loop needs over 100 N m (such arms flew once the test's motors were made strong
enough; the time-free oracle agreed there to 9e-16). Hence 5e-8 rad for the IVP comparisons
and 1e-11 rad (over three orders above the measured ~6e-15) for the time-free one.
"""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from services.messages import parse_mission
from services.simulate import run_mission
from tests.support.planar_arm import (
    JointLoop,
    PlanarArm,
    base_angle,
    base_angle_geometric,
    coefficients,
    coefficients_numeric,
    loop_rotation_geometric,
    urdf,
)

IVP_TOL = 5e-8  # rad: oracle integrated in time with solve_ivp (its own error reaches 1.03e-8)
GEOMETRIC_TOL = 1e-11  # rad: oracle as a line integral in joint space (quad)
_names = itertools.count()


def _write_urdf(folder: Path, arm: PlanarArm) -> Path:
    # A fresh file name every time: the project caches robots by URDF path (lru_cache), so
    # rewriting one path with other parameters would silently reuse the first model.
    path = folder / f"planar-{next(_names)}.urdf"
    path.write_text(urdf(arm))
    return path


def _run(urdf_path: Path, waypoints: np.ndarray, step: float):
    spec = parse_mission({
        "id": "planar-loop", "robot": str(urdf_path), "ee_frame": "probe",
        "initial": {"joints": waypoints[0].tolist()},
        "trajectory": [{"type": "joints", "waypoints": waypoints[1:].tolist(),
                        "duration": step}],
        "control": {"rate_hz": 1000}, "state_rate_hz": 100})
    return run_mission(spec)


def _check_against_oracle(arm: PlanarArm, waypoints: np.ndarray, step: float,
                          urdf_path: Path) -> dict[str, float]:
    result = _run(urdf_path, waypoints, step)
    s = result.summary
    assert s.status == "completed", s.failure
    assert s.rate_limited_steps == 0
    loop = JointLoop(waypoints, step)
    a = result.trace.arrays()
    t = a["t"]
    assert t[0] == 0.0 and t[-1] == pytest.approx(loop.duration, abs=1e-12)

    # The joints are where the plan puts them, so the oracle may use the planned θ(t).
    assert np.abs(a["q"] - loop.theta(t)).max() < 1e-8

    phi_ivp = base_angle(arm, loop, t)
    phi_geo = base_angle_geometric(arm, loop, t)
    phi_end = loop_rotation_geometric(arm, waypoints)
    yaw = a["base_rpy"][:, 2]
    yaw_end = math.radians(s.base_rpy_change_deg[2])
    err = {
        "curve_ivp": float(np.abs(yaw - phi_ivp).max()),
        "curve_geometric": float(np.abs(yaw - phi_geo).max()),
        "end_ivp": abs(yaw_end - phi_ivp[-1]),
        "end_geometric": abs(yaw_end - phi_end),
        "phi_end": phi_end,
    }
    assert err["curve_ivp"] < IVP_TOL, err
    assert err["end_ivp"] < IVP_TOL, err
    assert err["curve_geometric"] < GEOMETRIC_TOL, err
    assert err["end_geometric"] < GEOMETRIC_TOL, err
    assert abs(yaw[-1] - yaw_end) < 1e-12  # trace and summary agree
    assert abs(math.radians(s.base_rotation_deg) - abs(phi_end)) < GEOMETRIC_TOL

    # Planar: no roll, pitch or out-of-plane motion; the CoM stays put; zero momentum.
    assert np.abs(a["base_rpy"][:, :2]).max() < 1e-12
    assert np.abs(a["base_xyz"][:, 2]).max() < 1e-12
    assert s.max_com_drift < 1e-9
    assert s.max_momentum < 1e-9
    return err


def test_oracle_closed_form_matches_its_definition():
    """The hand-expanded a, b1, b2 equal the CoM-relative definition (finite differences)."""
    arm = PlanarArm()
    for theta in np.random.default_rng(7).uniform(-math.pi, math.pi, (20, 2)):
        np.testing.assert_allclose(coefficients(arm, theta), coefficients_numeric(arm, theta),
                                   rtol=0, atol=1e-8)


def test_closed_joint_loop_turns_the_base_as_the_planar_oracle_says(tmp_path):
    arm = PlanarArm()
    waypoints = np.array([[0.3, 0.8], [1.3, 0.8], [1.3, -0.4], [0.3, -0.4], [0.3, 0.8]])
    err = _check_against_oracle(arm, waypoints, 2.0, _write_urdf(tmp_path, arm))
    # A closed loop in joint space leaves a net base rotation (non-holonomic).
    assert abs(err["phi_end"]) > 1e-3, err
    assert err["phi_end"] == pytest.approx(0.0132828305, abs=1e-9)  # this arm and loop


@settings(max_examples=5, deadline=None)
@given(
    m0=st.floats(10.0, 200.0), inertia0=st.floats(1.0, 40.0),
    a0x=st.floats(0.1, 1.0), a0y=st.floats(-0.5, 0.5),
    m1=st.floats(1.0, 10.0), l1=st.floats(0.4, 1.5), f1=st.floats(0.2, 0.8),
    inertia1=st.floats(0.02, 1.0),
    m2=st.floats(1.0, 10.0), l2=st.floats(0.4, 1.5), f2=st.floats(0.2, 0.8),
    inertia2=st.floats(0.02, 1.0),
    start=st.tuples(st.floats(-1.5, 1.5), st.floats(-1.5, 1.5)),
    amplitude=st.tuples(st.floats(0.2, 1.2), st.floats(0.2, 1.2)),
    signs=st.tuples(st.sampled_from([-1.0, 1.0]), st.sampled_from([-1.0, 1.0])),
)
def test_joint_loops_match_the_oracle_for_other_arms(
    tmp_path_factory, m0, inertia0, a0x, a0y, m1, l1, f1, inertia1, m2, l2, f2, inertia2,
    start, amplitude, signs,
):
    arm = PlanarArm(m0=m0, I0=inertia0, a0x=a0x, a0y=a0y, m1=m1, l1=l1, c1=f1 * l1,
                    I1=inertia1, m2=m2, c2=f2 * l2, l2=l2, I2=inertia2)
    d1, d2 = signs[0] * amplitude[0], signs[1] * amplitude[1]
    w0 = np.array(start)
    waypoints = np.array([w0, w0 + [d1, 0.0], w0 + [d1, d2], w0 + [0.0, d2], w0])
    _check_against_oracle(arm, waypoints, 1.0, _write_urdf(tmp_path_factory.mktemp("arm"), arm))
