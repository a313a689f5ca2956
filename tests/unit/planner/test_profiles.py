"""θc profiles: eq. (11) boundary conditions, derivatives against finite differences."""

from __future__ import annotations

import math

import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from services.planner import angle_profile, quintic, quintic_in_time, trapezoid_angle

TWO_PI = 2.0 * math.pi


@pytest.mark.parametrize("profile", ["quintic", "trapezoid"])
@given(duration=st.floats(0.5, 500.0), blend=st.floats(0.01, 0.5))
@settings(max_examples=60, deadline=None)
def test_eq11_boundary_conditions(profile, duration, blend):
    """θc(0) = 0, θc(tf) = 2π, θ̇c = θ̈c = 0 at both ends."""
    th0, dth0, ddth0 = angle_profile(profile, 0.0, duration, TWO_PI, blend)
    th1, dth1, ddth1 = angle_profile(profile, duration, duration, TWO_PI, blend)
    assert (th0, dth0, ddth0) == (0.0, 0.0, 0.0)
    assert th1 == pytest.approx(TWO_PI, abs=1e-12) and dth1 == 0.0 and ddth1 == 0.0
    # ... and the limits from inside agree (no jump at the ends).
    eps = duration * 1e-7
    a = angle_profile(profile, eps, duration, TWO_PI, blend)
    b = angle_profile(profile, duration - eps, duration, TWO_PI, blend)
    assert abs(a[0]) < 1e-9 and abs(a[1]) < 1e-5 and abs(b[0] - TWO_PI) < 1e-9 and abs(b[1]) < 1e-5
    # θ̈ → 0 at the ends: it shrinks with the distance from the end (linearly).
    a10 = angle_profile(profile, eps / 10, duration, TWO_PI, blend)
    b10 = angle_profile(profile, duration - eps / 10, duration, TWO_PI, blend)
    assert abs(a10[2]) <= abs(a[2]) / 5 + 1e-15 and abs(b10[2]) <= abs(b[2]) / 5 + 1e-15


@pytest.mark.parametrize("profile", ["quintic", "trapezoid"])
@given(duration=st.floats(1.0, 100.0), blend=st.floats(0.05, 0.5), frac=st.floats(0.001, 0.999))
@settings(max_examples=80, deadline=None)
def test_derivatives_match_finite_differences(profile, duration, blend, frac):
    t = frac * duration
    h = 1e-6 * duration
    if profile == "trapezoid":  # the jerk jumps where blends meet the cruise: FD is O(h) there
        tb = blend * duration
        assume(min(abs(t - tb), abs(t - (duration - tb))) > 100 * h)
    f = lambda s: angle_profile(profile, s, duration, TWO_PI, blend)  # noqa: E731
    th, dth, ddth = f(t)
    assert dth == pytest.approx((f(t + h)[0] - f(t - h)[0]) / (2 * h), rel=1e-5, abs=1e-7)
    assert ddth == pytest.approx((f(t + h)[1] - f(t - h)[1]) / (2 * h), rel=1e-4, abs=1e-5)


@given(duration=st.floats(1.0, 100.0), blend=st.floats(0.05, 0.5))
@settings(max_examples=40, deadline=None)
def test_trapezoid_has_a_constant_rate_cruise_and_continuous_acceleration(duration, blend):
    tb = blend * duration
    rate = TWO_PI / (duration - tb)
    if duration - 2 * tb > 1e-6:
        mid = trapezoid_angle(duration / 2, duration, TWO_PI, blend)
        assert mid[1] == pytest.approx(rate) and mid[2] == 0.0
    for join in (tb, duration - tb):  # θ̈ continuous where the blends meet the cruise
        left = trapezoid_angle(join - 1e-9 * duration, duration, TWO_PI, blend)
        right = trapezoid_angle(join + 1e-9 * duration, duration, TWO_PI, blend)
        assert left[2] == pytest.approx(right[2], abs=1e-5 * rate / tb)
    # The rate never exceeds its plateau and never runs backwards.
    for k in range(101):
        _, d, _ = trapezoid_angle(duration * k / 100, duration, TWO_PI, blend)
        assert -1e-12 <= d <= rate * (1 + 1e-12)


def test_quintic_shape():
    assert quintic(0.0) == (0.0, 0.0, 0.0)
    assert quintic(1.0) == (1.0, 0.0, 0.0)
    assert quintic(0.5)[0] == pytest.approx(0.5)
    assert quintic(0.5)[1] == pytest.approx(1.875)  # the peak rate the approach is sized by
    s, ds, dds = quintic_in_time(2.0, 4.0, 10.0)
    assert (s, ds, dds) == pytest.approx((5.0, 10.0 * 1.875 / 4.0, 0.0))


def test_unknown_profile():
    with pytest.raises(ValueError, match="unknown profile"):
        angle_profile("cubic", 0.1, 1.0, 1.0, 0.2)
