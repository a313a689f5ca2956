"""The fast paths of the control loop and of the recorder give what the plain ones give:
messages built without validation equal validated ones, the one-factorisation solve equals
damped least squares where no damping applies, terms() equals evaluate(), the float
Magnus step and circle target equal their numpy formulas bit for bit, the kept zstd
context writes the bytes of zstandard at its level, and a clearance's `t` read from its head
is the parsed one."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pinocchio as pin
import pytest
import zstandard
from hypothesis import given, settings
from hypothesis import strategies as st
from pydantic import Field

from services.collision import checker_for
from services.floating import FreeFloating, magnus4
from services.kinematics.control import SquareSolver, dls_solve
from services.messages import Clearance, PairDistance, RobotState, encode, trusted
from services.messages._geometry import Frozen
from services.planner.reference import CompiledPlan

vec6 = st.lists(st.floats(-2.0, 2.0), min_size=6, max_size=6).map(np.array)


def test_states_and_clearances_built_unvalidated_equal_validated(paper_run, paper_spec, chaser):
    states = paper_run.states[::500]
    checker = checker_for(paper_spec, chaser)
    assert checker is not None
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a numpy scalar where a field wants a bool or float
        for s in states:
            assert RobotState.model_validate_json(s.model_dump_json()) == s
            c = checker.check(s)
            assert Clearance.model_validate_json(c.model_dump_json()) == c
    assert all(type(s.rate_limited) is bool and type(s.sigma_min) is float for s in states)
    for m in [*states, checker.check(states[0]), paper_run.plan, paper_spec, paper_run.summary]:
        assert encode(m) == m.model_dump_json().encode()  # the serializer's bytes, not re-encoded


def test_trusted_refuses_a_class_with_aliases():
    class Aliased(Frozen):
        x: float = Field(alias="y")

    with pytest.raises(TypeError, match="Aliased"):
        trusted(Aliased, {"x": 1.0})


@given(seed=st.integers(0, 2**31 - 1))
@settings(max_examples=40, deadline=None)
def test_square_solver_is_damped_least_squares_away_from_singularities(seed):
    rng = np.random.default_rng(seed)
    jac = rng.normal(size=(6, 6))
    x = rng.normal(size=6)
    solver = SquareSolver()
    solver.x[:] = x
    rates, sigma = solver.solve(jac, 0.05, 1e-3)
    expected, smin = dls_solve(jac, x, 0.05, 1e-3)
    assert np.allclose(rates, expected, rtol=1e-9, atol=1e-9 * np.abs(expected).max())
    assert sigma is None or sigma == pytest.approx(smin)


def test_square_solver_damps_near_a_singularity():
    jac = np.diag([1.0, 1.0, 1.0, 1.0, 1.0, 1e-6])
    x = np.ones(6)
    solver = SquareSolver()
    solver.halves[:] = x.reshape(2, 3)
    rates, sigma = solver.solve(jac, 0.05, 1e-3)
    expected, smin = dls_solve(jac, x, 0.05, 1e-3)
    assert sigma == smin and np.array_equal(rates, expected)
    assert abs(rates[5]) < 1.0  # damped: far below the undamped 1e6


@given(theta=vec6, rates=vec6)
@settings(max_examples=30, deadline=None)
def test_terms_are_evaluate_and_survive_the_midpoint(chaser, theta, rates):
    ff = FreeFloating(chaser)
    ev = ff.evaluate(theta)
    g, jstar, ee = ff.terms(theta)
    ff.base_twist(0.5 * theta, rates)  # the step's midpoint, between terms() and com()
    ff.momentum(pin.SE3.Identity(), theta, g @ rates, rates)
    assert np.array_equal(g, ev.base_map) and np.array_equal(jstar, ev.jacobian)
    assert np.array_equal(ee.translation, ev.ee_position)
    assert np.array_equal(ee.rotation, ev.ee_rotation)
    assert np.array_equal(ff.com(), ev.com)
    # J* = J_m − J_b A_b⁻¹ A_m written out with numpy: the same floats as the one BLAS call.
    m, d = chaser.model, chaser.model.createData()
    q = pin.neutral(m)
    q[7:] = theta
    a = pin.computeCentroidalMap(m, d, q)
    pin.computeJointJacobians(m, d, q)
    jac = pin.getFrameJacobian(m, d, chaser.ee_frame_id, pin.LOCAL_WORLD_ALIGNED)
    h = np.linalg.solve(a[:, :6], a[:, 6:])
    assert np.allclose(jstar, jac[:, 6:] - jac[:, :6] @ h, atol=1e-12)


@given(v0=vec6, vm=vec6, v1=vec6)
@settings(max_examples=50, deadline=None)
def test_magnus_on_floats_is_numpys_formula(v0, vm, v1):
    dt = 1e-3
    br = np.r_[np.cross(v0[3:], v1[:3]) + np.cross(v0[:3], v1[3:]), np.cross(v0[3:], v1[3:])]
    numpy_form = (dt / 6.0) * (v0 + 4.0 * vm + v1) + (dt * dt / 12.0) * br
    assert np.allclose(magnus4(v0, vm, v1, dt), numpy_form, rtol=0, atol=1e-18)


def test_circle_target_is_the_numpy_formula(paper_run):
    reference = CompiledPlan(paper_run.plan)
    circle = next(i for i, s in enumerate(paper_run.plan.segments) if s.type == "circle")
    part = reference.parts[circle]
    for t in np.linspace(0.0, paper_run.plan.segments[circle].duration, 37):
        th = part.angle(float(t))[0]
        p, _, _ = part.target(float(t))
        assert np.array_equal(p, part.c + math.cos(th) * part.e1 + math.sin(th) * part.e2)


def test_kept_zstd_context_writes_zstandards_bytes():
    import mcap.writer

    from services.recorder.mcap_writer import ZSTD_HASH_LOG, ZSTD_LEVEL

    rng = np.random.default_rng(3)
    params = zstandard.ZstdCompressionParameters.from_level(ZSTD_LEVEL, hash_log=ZSTD_HASH_LOG)
    for size in (10, 5000, 70000):
        data = rng.integers(0, 40, size=size, dtype=np.uint8).tobytes()
        kept = mcap.writer.zstandard.compress(data)  # the recorder's, at its level and table
        assert kept == zstandard.ZstdCompressor(compression_params=params).compress(data)
        assert zstandard.decompress(kept) == data


def _partial_parse_t(payload: bytes) -> float | None:
    """The plain path: a clearance's head parsed as JSON (partial), as the recorder did."""
    import pydantic_core

    head = pydantic_core.from_json(payload[:256], allow_partial=True)
    return head["t"] if "min_distance" in head and isinstance(head.get("t"), float) else None


@settings(max_examples=300, deadline=None)
@given(t=st.floats(allow_nan=False, allow_infinity=False), seq=st.integers(0, 2**40),
       mission=st.from_regex(r"[a-z0-9][a-z0-9-]{0,62}", fullmatch=True))
def test_a_clearances_t_read_from_its_head_is_the_parsed_one(t, seq, mission):
    from services.recorder.recording import _CLEARANCE_HEAD, _parse

    pair = PairDistance(a="link1", b="box", distance=0.1, point_a=[0.0, 0.0, 0.0], point_b=[0.1, 0.0, 0.0])
    c = Clearance(mission_id=mission, seq=seq, t=t, min_distance=0.1, closest=pair,
                  in_collision=False, below_margin=False, closest_pairs=[pair] * 5)
    payload = c.model_dump_json().encode()
    assert _CLEARANCE_HEAD.match(payload) is not None  # the fast path is the one taken
    assert _parse("clearance", payload) == {"t": _partial_parse_t(payload)}


def test_a_clearance_head_the_regex_does_not_read_is_parsed():
    from services.recorder.recording import _parse

    assert _parse("clearance", b'{"seq":3,"mission_id":"m","t":1.5,"min_distance":0.2}') == {"t": 1.5}
    assert _parse("clearance", b'{"mission_id":"m","seq":3,"t":"x","min_distance":0.2}')["t"] == "x"
