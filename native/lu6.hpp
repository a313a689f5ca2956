// A 6×6 LU with partial pivoting, for the centroidal map's base block and the arm's J*: Eigen's
// PartialPivLU step for step (its unblocked algorithm: the first largest |a_ik| as the pivot,
// the rows swapped, the column divided by the pivot, the rank-1 update a_ij − l_ik u_kj), so the
// factors are the very same floats, and solved through Eigen's own triangular solvers as
// PartialPivLU::solve solves; without the generic blocked code around it (Eigen's 6×6 LU
// ~2,200 instructions, this one ~500: docs/decisions/0048). Used by the mission loop and by
// bench/kinematics.py's reference evaluation (bench/reference), so the bound counts the same LU.
#pragma once

#include <Eigen/Dense>

#include <cmath>

class Lu6 {
 public:
  using Matrix6d = Eigen::Matrix<double, 6, 6>;

  template <typename M>
  void compute(const Eigen::MatrixBase<M>& a) {
    lu_ = a;
    for (int k = 0; k < 6; ++k) {
      int p = k;
      double best = std::abs(lu_(k, k));
      for (int i = k + 1; i < 6; ++i) {
        const double s = std::abs(lu_(i, k));
        if (s > best) {
          best = s;
          p = i;
        }
      }
      perm_[k] = p;
      if (best != 0.0) {
        if (p != k) lu_.row(k).swap(lu_.row(p));
        const double pivot = lu_(k, k);
        for (int i = k + 1; i < 6; ++i) lu_(i, k) /= pivot;
      }
      for (int j = k + 1; j < 6; ++j) {
        const double u = lu_(k, j);
        for (int i = k + 1; i < 6; ++i) lu_(i, j) -= lu_(i, k) * u;
      }
    }
  }

  // No zero pivot: the matrix is regular (what the loop's lu_ok says of Eigen's LU).
  bool ok() const {
    for (int i = 0; i < 6; ++i)
      if (lu_(i, i) == 0.0) return false;
    return true;
  }

  // b ← A⁻¹ b (b: 6 rows, any columns), as PartialPivLU::solve: P b, then L, then U.
  template <typename B>
  void solve_in_place(Eigen::MatrixBase<B>& b) const {
    for (int k = 0; k < 6; ++k)
      if (perm_[k] != k) b.row(k).swap(b.row(perm_[k]));
    lu_.triangularView<Eigen::UnitLower>().solveInPlace(b);
    lu_.triangularView<Eigen::Upper>().solveInPlace(b);
  }

  // ‖A⁻¹‖²_F, by substitution (the row permutation leaves the norm as it is: ‖U⁻¹L⁻¹‖²_F). A
  // threshold's test only (J*'s σ_min ≥ 1/‖J*⁻¹‖_F), never a result.
  double inverse_squared_norm() const {
    Matrix6d x = Matrix6d::Identity();
    for (int c = 0; c < 6; ++c) {
      for (int i = c + 1; i < 6; ++i) {
        double s = x(i, c);
        for (int k = c; k < i; ++k) s -= lu_(i, k) * x(k, c);
        x(i, c) = s;
      }
      for (int i = 5; i >= 0; --i) {
        double s = x(i, c);
        for (int k = i + 1; k < 6; ++k) s -= lu_(i, k) * x(k, c);
        x(i, c) = s / lu_(i, i);
      }
    }
    return x.squaredNorm();
  }

 private:
  Matrix6d lu_ = Matrix6d::Identity();
  int perm_[6] = {0, 1, 2, 3, 4, 5};
};
