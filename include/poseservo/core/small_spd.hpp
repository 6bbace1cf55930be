#pragma once
/// Small dense symmetric positive definite systems (n up to ~20: joint-space mass matrices,
/// the control Hessians of a DDP backward pass) with plain loops. At these sizes Eigen's blocked
/// LLT and triangular solves spend several times more instructions on dispatch and packing than
/// on arithmetic.
///
/// The factor keeps L (A = L L^T) in the lower triangle of a square matrix, with 1 / L_jj on the
/// diagonal (the solves only ever divide by it). Matrices are any Eigen dense type, by reference.

#include <cmath>
#include <limits>

#include <Eigen/Core>

namespace poseservo::spd {

/// Factors the symmetric A (its lower triangle is read) into L. Returns false, leaving L
/// partly written, when A is not positive definite (or holds NaN).
template <class MatA, class MatL>
bool factor(const MatA& A, MatL& L) {
  using S = typename MatL::Scalar;
  const Eigen::Index n = A.rows();
  for (Eigen::Index j = 0; j < n; ++j) {
    S d = A(j, j);
    for (Eigen::Index k = 0; k < j; ++k) d -= L(j, k) * L(j, k);
    if (!(d > S(0))) return false;
    const S inv = S(1) / std::sqrt(d);
    L(j, j) = inv;
    for (Eigen::Index i = j + 1; i < n; ++i) {
      S x = A(i, j);
      for (Eigen::Index k = 0; k < j; ++k) x -= L(i, k) * L(j, k);
      L(i, j) = x * inv;
    }
  }
  return true;
}

/// X = A^-1 X in place (X: n x m, a vector is n x 1), with L from factor().
template <class MatL, class MatX>
void solveInPlace(const MatL& L, MatX& X) {
  using S = typename MatX::Scalar;
  const Eigen::Index n = L.rows();
  for (Eigen::Index c = 0; c < X.cols(); ++c) {
    for (Eigen::Index i = 0; i < n; ++i) {  // L y = x
      S x = X(i, c);
      for (Eigen::Index k = 0; k < i; ++k) x -= L(i, k) * X(k, c);
      X(i, c) = x * L(i, i);
    }
    for (Eigen::Index i = n - 1; i >= 0; --i) {  // L^T z = y
      S x = X(i, c);
      for (Eigen::Index k = i + 1; k < n; ++k) x -= L(k, i) * X(k, c);
      X(i, c) = x * L(i, i);
    }
  }
}

namespace detail {
template <class S>
struct Columns {  // raw column operations of the right solves
  Eigen::Index m;
  void axpy(S* to, const S* from, S a) const {
    for (Eigen::Index r = 0; r < m; ++r) to[r] -= a * from[r];
  }
  void scale(S* to, S a) const {
    for (Eigen::Index r = 0; r < m; ++r) to[r] *= a;
  }
};
}  // namespace detail

/// X = X L^-T in place (X: m x n, column-major with contiguous columns), with L from factor():
/// the first half of solveRightInPlace. With Y = X L^-T, Y Y^T = X A^-1 X^T.
template <class MatL, class MatX>
void solveRightTransposedInPlace(const MatL& L, MatX& X) {
  using S = typename MatX::Scalar;
  static_assert(!MatX::IsRowMajor, "solveRightTransposedInPlace works on contiguous columns");
  const Eigen::Index n = L.rows(), stride = X.outerStride();
  const detail::Columns<S> col{X.rows()};
  S* x = X.data();
  for (Eigen::Index j = 0; j < n; ++j) {  // Y L^T = X
    for (Eigen::Index k = 0; k < j; ++k) col.axpy(x + j * stride, x + k * stride, L(j, k));
    col.scale(x + j * stride, L(j, j));
  }
}

/// X = X L^-1 in place (the second half of solveRightInPlace), with L from factor().
template <class MatL, class MatX>
void solveRightLowerInPlace(const MatL& L, MatX& X) {
  using S = typename MatX::Scalar;
  static_assert(!MatX::IsRowMajor, "solveRightLowerInPlace works on contiguous columns");
  const Eigen::Index n = L.rows(), stride = X.outerStride();
  const detail::Columns<S> col{X.rows()};
  S* x = X.data();
  for (Eigen::Index j = n - 1; j >= 0; --j) {  // Z L = Y
    for (Eigen::Index k = j + 1; k < n; ++k) col.axpy(x + j * stride, x + k * stride, L(k, j));
    col.scale(x + j * stride, L(j, j));
  }
}

/// X = X A^-1 in place (X: m x n, column-major with contiguous columns), with L from factor().
/// Works on whole columns of X: the form to use when X has many rows (DDP gains
/// K^T = Qxu Quu^-1). Raw column loops: Eigen's per-column expressions cost more than the
/// arithmetic at these sizes.
template <class MatL, class MatX>
void solveRightInPlace(const MatL& L, MatX& X) {
  solveRightTransposedInPlace(L, X);
  solveRightLowerInPlace(L, X);
}

/// The lower triangle (diagonal included) of Q -= Y Y^T (Y: m x k, Q: m x m, both column-major);
/// Q's strict upper triangle is not touched. Half the multiplications of the full product.
template <class MatY, class MatQ>
void subtractLowerGram(const MatY& Y, MatQ& Q) {
  using S = typename MatQ::Scalar;
  static_assert(!MatY::IsRowMajor && !MatQ::IsRowMajor, "subtractLowerGram works on contiguous columns");
  const Eigen::Index m = Y.rows(), ys = Y.outerStride(), qs = Q.outerStride();
  const S* y = Y.data();
  S* q = Q.data();
  for (Eigen::Index c = 0; c < m; ++c)
    for (Eigen::Index k = 0; k < Y.cols(); ++k) {
      const S a = y[c + k * ys];
      const S* yk = y + k * ys;
      for (Eigen::Index r = c; r < m; ++r) q[r + c * qs] -= a * yk[r];
    }
}

/// Ainv = A^-1 (both triangles), with L from factor(); L is overwritten by L^-1.
template <class MatL, class MatX>
void inverse(MatL& L, MatX& Ainv) {
  using S = typename MatL::Scalar;
  const Eigen::Index n = L.rows();
  // L^-1 in place, column by column: column j's entries below the diagonal need only the
  // entries of L^-1 above them in the same column, and L's own rows right of column j.
  for (Eigen::Index j = 0; j < n; ++j)
    for (Eigen::Index i = j + 1; i < n; ++i) {
      S x = S(0);
      for (Eigen::Index k = j; k < i; ++k) x -= L(i, k) * L(k, j);  // L(j, j) is already 1 / L_jj
      L(i, j) = x * L(i, i);
    }
  // A^-1 = L^-T L^-1: (i, j) = sum over k >= max(i, j) of Linv(k, i) Linv(k, j).
  for (Eigen::Index j = 0; j < n; ++j)
    for (Eigen::Index i = j; i < n; ++i) {
      S x = S(0);
      for (Eigen::Index k = i; k < n; ++k) x += L(k, i) * L(k, j);
      Ainv(i, j) = x;
      Ainv(j, i) = x;
    }
}

/// Ainv = A^-1 through a Cholesky factor in the workspace L; NaN everywhere when A is not
/// positive definite (callers' finiteness checks catch it).
template <class MatA, class MatL, class MatX>
void invert(const MatA& A, MatL& L, MatX& Ainv) {
  if (!factor(A, L)) {
    Ainv.setConstant(std::numeric_limits<typename MatX::Scalar>::quiet_NaN());
    return;
  }
  inverse(L, Ainv);
}

}  // namespace poseservo::spd
