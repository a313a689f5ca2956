"""The control's two solves of J*θ̇ = x (services.kinematics.control): `fast_solve`, the one
the simulation calls, is `dls_solve` (damped least squares through the SVD) wherever it takes
its shortcut (θ̇ = J⁻¹x), and is `dls_solve` itself everywhere else.

The Jacobians are built from their singular values, J = U diag(σ) Vᵀ with random orthonormal
U and V, so each draw says where it stands: well-conditioned (every σ far above the damping
threshold ε), near-singular (σ_min around ε, where the damping starts), or singular."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from services.kinematics.control import dls_solve, fast_solve

EPS = np.finfo(float).eps
# Both solves are backward stable: they differ by a few κ(J)·eps relative (measured: < 4).
AGREE = 64.0


def orthonormal(n: int) -> st.SearchStrategy[np.ndarray]:
    """A random n×n orthonormal matrix: the Q of a Gaussian matrix's QR. Drawn from a seed
    (hypothesis shrinks the seed, the σ and the command, not 2n² entries: 20x faster)."""
    return st.integers(0, 2**32 - 1).map(
        lambda seed: np.linalg.qr(np.random.default_rng(seed).normal(size=(n, n)))[0])


@st.composite
def problems(draw, square: bool = False, regime: str | None = None):
    """(J, x, damping, threshold, σ): a 6×n Jacobian with singular values σ (descending), in
    one of three regimes: "well" (every σ ≥ √6·ε), "edge" (σ_min within a factor 3 of ε, the
    others well above: where the shortcut's bound decides) or "any" (σ from 1e-4·ε to 1e3·ε,
    and rank-deficient half of the time: near-singular and singular)."""
    regime = regime or draw(st.sampled_from(["well", "edge", "any"]))
    n = 6 if square or regime != "any" else draw(st.integers(1, 8))
    threshold = draw(st.floats(1e-3, 1.0))
    damping = draw(st.floats(0.0, 0.5))
    k = min(6, n)
    lowest, others = {"well": ((math.log10(math.sqrt(6) * (1 + 1e-6)), 3.0),) * 2,
                      "edge": ((-0.5, 0.5), (0.5, 3.0)),
                      "any": ((-4.0, 3.0), (-4.0, 3.0))}[regime]
    exponents = [draw(st.floats(*lowest))] + [draw(st.floats(*others)) for _ in range(k - 1)]
    sigma = np.sort([threshold * 10.0 ** e for e in exponents])[::-1]
    if regime == "any" and draw(st.booleans()):
        sigma[draw(st.integers(0, k - 1)):] = 0.0  # singular: rank below k
    u, v = draw(orthonormal(6)), draw(orthonormal(n))
    jac = u[:, :k] @ np.diag(sigma) @ v[:, :k].T
    x = draw(arrays(float, 6, elements=st.floats(-10.0, 10.0)))
    return jac, x, damping, threshold, sigma


def condition(sigma: np.ndarray) -> float:
    return float(sigma[0] / sigma[-1]) if sigma[-1] > 0 else math.inf


@pytest.mark.filterwarnings("ignore:invalid value encountered:RuntimeWarning")  # the NaN case
@settings(max_examples=200, deadline=None)
@given(problems())
def test_fast_solve_is_the_damped_least_squares_solve(problem):
    jac, x, damping, threshold, sigma = problem
    fast, fast_sigma = fast_solve(jac, x, damping, threshold)
    dls, dls_sigma = dls_solve(jac, x, damping, threshold)
    if fast_sigma is None:  # the shortcut, θ̇ = J⁻¹x ...
        assert jac.shape == (6, 6)
        # ... only where damped least squares applies no damping either: σ_min ≥ ε (up to
        # the rounding of the bound it decides on) ...
        assert dls_sigma >= threshold * (1 - 1e-9), (dls_sigma, threshold)
        # ... and then the same rates, to a few κ(J)·eps.
        bound = AGREE * condition(sigma) * EPS * np.linalg.norm(dls)
        assert np.linalg.norm(fast - dls) <= bound, (np.linalg.norm(fast - dls), bound)
    else:  # no shortcut: it is dls_solve, bit for bit, σ_min and all (NaN where it gives
        # NaN: with damping 0 at an exact singularity, σ/(σ² + 0) is 0/0)
        assert np.array_equal(fast, dls, equal_nan=True) and fast_sigma == dls_sigma


@settings(max_examples=100, deadline=None)
@given(problems(regime="well"))
def test_a_well_conditioned_square_jacobian_takes_the_shortcut(problem):
    """‖J⁻¹‖_F² = Σ σ_i⁻² ≤ 6/σ_min²: σ_min ≥ √6·ε guarantees the bound holds, so the fast
    path is really taken (and, by the test above, right), not dead code."""
    jac, x, damping, threshold, sigma = problem
    fast, fast_sigma = fast_solve(jac, x, damping, threshold)
    assert fast_sigma is None
    dls, dls_sigma = dls_solve(jac, x, damping, threshold)
    assert dls_sigma >= threshold
    assert np.linalg.norm(fast - dls) <= AGREE * condition(sigma) * EPS * np.linalg.norm(dls)


@pytest.mark.filterwarnings("ignore:invalid value encountered:RuntimeWarning")
@settings(max_examples=100, deadline=None)
@given(problems())
def test_below_the_threshold_the_damping_keeps_the_rates_bounded(problem):
    """Where σ_min < ε (near-singular or singular) neither solve takes the undamped inverse:
    with damping λ > 0 the rates stay within |x| / (2 λ_eff) of the damped formula, however
    small σ_min is; the regime is decided on the same σ_min by both."""
    jac, x, damping, threshold, sigma = problem
    fast, fast_sigma = fast_solve(jac, x, damping, threshold)
    dls, dls_sigma = dls_solve(jac, x, damping, threshold)
    smin = sigma[-1] if jac.shape[1] >= 6 else 0.0
    if smin >= threshold * (1 - 1e-6):
        return  # the undamped regime (or too close to call): the first test's
    assert fast_sigma is not None  # no shortcut below the threshold: ‖J⁻¹‖_F ≥ 1/σ_min > 1/ε
    assert dls_sigma < threshold
    lam2 = damping**2 * (1 - (dls_sigma / threshold) ** 2)
    if lam2 > 0:
        # Each component σ/(σ² + λ²)·(uᵀx) is at most |uᵀx| / (2λ): no blow-up at σ → 0.
        assert np.linalg.norm(fast) <= np.linalg.norm(x) / (2 * math.sqrt(lam2)) * (1 + 1e-9)
