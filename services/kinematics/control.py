"""Resolved-motion-rate control with pose feedback and damped least squares.

θ̇ = J*ᵀ (J* J*ᵀ + λ² I)⁻¹ (ẋ_d + K e), computed through the SVD J* = U Σ Vᵀ as
θ̇ = V diag(σ_i / (σ_i² + λ²)) Uᵀ (ẋ_d + K e). The damping is zero while the smallest
singular value σ_min stays above the threshold ε and grows smoothly below it
(Nakamura & Hanafusa): λ² = λ_max² (1 − (σ_min/ε)²), so tracking is exact away from
singularities and bounded near them. The pose error is e = [p_d − p; log(R_d Rᵀ)].
"""

from __future__ import annotations

import numpy as np
from scipy.linalg.lapack import dgesdd, dgesv

_EYE6 = np.eye(6)


def dls_solve(jac: np.ndarray, x: np.ndarray, damping: float, threshold: float) -> tuple[np.ndarray, float]:
    """Damped least-squares solution of J θ̇ = x; returns (θ̇, σ_min)."""
    u, s, vt, info = dgesdd(jac, compute_uv=1, full_matrices=0)
    if info != 0:
        raise np.linalg.LinAlgError("SVD of the generalized Jacobian did not converge")
    smin = float(s[-1]) if len(s) == jac.shape[0] else 0.0  # fewer joints than 6: rank < 6
    if smin >= threshold:
        return vt.T @ ((u.T @ x) / s), smin
    lam2 = damping * damping * (1.0 - (smin / threshold) ** 2)
    return vt.T @ ((s / (s * s + lam2)) * (u.T @ x)), smin


def fast_solve(jac: np.ndarray, x: np.ndarray, damping: float,
               threshold: float) -> tuple[np.ndarray, float | None]:
    """dls_solve's result, cheaper when J is square and clearly regular.

    σ_min ≥ 1/‖J⁻¹‖_F, so when that bound is at or above the threshold no damping applies
    and θ̇ = J⁻¹x exactly; σ_min itself is then not computed (None). Otherwise, or when J is
    not square or not invertible, this is dls_solve. (The control loop keeps one SquareSolver,
    which this is, with a buffer of its own.)
    """
    solver = SquareSolver()
    solver.x[:] = x
    return solver.solve(jac, damping, threshold)


class SquareSolver:
    """fast_solve's solve with one LAPACK call: J⁻¹ and J⁻¹x from one LU factorisation of J, the
    right-hand sides [I | x] in a buffer of its own (one solver per loop: not shared).

    The caller writes x into `x` (or, as two 3-vectors, into `halves`, a (2, 3) view of it)
    and calls `solve`."""

    def __init__(self) -> None:
        self._rhs = np.asfortranarray(np.hstack([_EYE6, np.zeros((6, 1))]))
        self.x = self._rhs[:, 6]
        self.halves = self.x.reshape(2, 3)
        assert np.shares_memory(self.halves, self._rhs)

    def solve(self, jac: np.ndarray, damping: float,
              threshold: float) -> tuple[np.ndarray, float | None]:
        if jac.shape == (6, 6):
            _, _, out, info = dgesv(jac, self._rhs)  # the buffer is copied, never overwritten
            if info == 0:
                inv = out.T[:6].ravel()  # out is column-major: J⁻¹'s columns are contiguous
                if inv @ inv * threshold * threshold <= 1.0:
                    return out[:, 6], None
        return dls_solve(jac, self.x.copy(), damping, threshold)


def sigma_min(jac: np.ndarray) -> float:
    _, s, _, info = dgesdd(jac, compute_uv=0)
    if info != 0:
        raise np.linalg.LinAlgError("SVD of the generalized Jacobian did not converge")
    return float(s[-1]) if len(s) == jac.shape[0] else 0.0
