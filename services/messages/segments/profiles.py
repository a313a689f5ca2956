"""Time scalings: each returns (value, first derivative, second derivative) at a time.

quintic(τ) on τ ∈ [0, 1]:  s = 10τ³ − 15τ⁴ + 6τ⁵, so s, ṡ, s̈ are 0 / 0 / 0 at τ = 0 and
1 / 0 / 0 at τ = 1.

trapezoid_angle(t; Θ, T, b): the paper's trapezoidal rate θ̇c with smooth blends of length
t_b = b·T. Rate peak ω = Θ / (T − t_b). On the blend-in u = t/t_b ∈ [0, 1]:
θ̇ = ω(3u² − 2u³), θ = ω t_b (u³ − u⁴/2), θ̈ = (ω/t_b)(6u − 6u²); cruise θ̇ = ω; the
blend-out mirrors the blend-in. So θ(0) = 0, θ(T) = Θ, and θ̇ = θ̈ = 0 at both ends (eq. 11),
with θ̈ continuous everywhere.
"""

from __future__ import annotations


def quintic(tau: float) -> tuple[float, float, float]:
    """Normalised quintic on τ ∈ [0, 1] (clamped outside): s, ds/dτ, d²s/dτ²."""
    if tau <= 0.0:
        return 0.0, 0.0, 0.0
    if tau >= 1.0:
        return 1.0, 0.0, 0.0
    t2 = tau * tau
    t3 = t2 * tau
    return (
        t3 * (10.0 - 15.0 * tau + 6.0 * t2),
        30.0 * t2 * (1.0 - 2.0 * tau + t2),
        60.0 * tau * (1.0 - 3.0 * tau + 2.0 * t2),
    )


def quintic_in_time(t: float, duration: float, total: float = 1.0) -> tuple[float, float, float]:
    """`total`·quintic(t / duration) and its time derivatives."""
    s, ds, dds = quintic(t / duration)
    return total * s, total * ds / duration, total * dds / (duration * duration)


def _blend_in(t: float, tb: float, rate: float) -> tuple[float, float, float]:
    u = t / tb
    u2 = u * u
    return rate * tb * (u2 * u - 0.5 * u2 * u2), rate * (3.0 * u2 - 2.0 * u2 * u), (
        rate / tb * (6.0 * u - 6.0 * u2)
    )


def trapezoid_angle(t: float, duration: float, total: float, blend: float) -> tuple[float, float, float]:
    """Trapezoidal-rate profile with smooth blends; `blend` is t_b / T in (0, 0.5]."""
    if t <= 0.0:
        return 0.0, 0.0, 0.0
    if t >= duration:
        return total, 0.0, 0.0
    tb = blend * duration
    rate = total / (duration - tb)
    if t < tb:
        return _blend_in(t, tb, rate)
    if t <= duration - tb:
        return rate * tb / 2.0 + rate * (t - tb), rate, 0.0
    a, da, dda = _blend_in(duration - t, tb, rate)
    return total - a, da, -dda


def angle_profile(
    profile: str, t: float, duration: float, total: float, blend: float
) -> tuple[float, float, float]:
    if profile == "quintic":
        return quintic_in_time(t, duration, total)
    if profile == "trapezoid":
        return trapezoid_angle(t, duration, total, blend)
    raise ValueError(f"unknown profile {profile!r}")
