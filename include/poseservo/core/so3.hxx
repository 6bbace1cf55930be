#pragma once
// Template bodies of SO3. Included by so3.hpp.

#include <cmath>

#include <Eigen/SVD>

#include "poseservo/core/error.hpp"

namespace poseservo {
namespace lie_detail {

// Series thresholds are chosen so that the truncated Taylor series and the closed forms agree to
// ~1e-15 relative at the switch point (checked in so3_test).

/// sin(x) / x
template <class S>
S sinc(S x) {
  using std::abs, std::sin;
  const S x2 = x * x;
  if (abs(x) < S(1e-3)) return S(1) - x2 / S(6) + x2 * x2 / S(120);
  return sin(x) / x;
}

/// (1 - cos(x)) / x^2, computed as sinc(x/2)^2 / 2 to avoid cancellation.
template <class S>
S oneMinusCosOverX2(S x) {
  const S s = sinc(x / S(2));
  return S(0.5) * s * s;
}

/// (x - sin(x)) / x^3
template <class S>
S xMinusSinOverX3(S x) {
  using std::abs, std::sin;
  const S x2 = x * x;
  if (abs(x) < S(0.25))
    return S(1) / S(6) -
           x2 * (S(1) / S(120) - x2 * (S(1) / S(5040) - x2 * (S(1) / S(362880) - x2 / S(39916800))));
  return (x - sin(x)) / (x2 * x);
}

/// (1 - (x/2) cot(x/2)) / x^2, the coefficient of W^2 in the inverse left Jacobian.
template <class S>
S jacobianInverseCoeff(S x) {
  using std::abs, std::cos, std::sin;
  const S x2 = x * x;
  if (abs(x) < S(0.1))
    return S(1) / S(12) +
           x2 * (S(1) / S(720) + x2 * (S(1) / S(30240) + x2 * (S(1) / S(1209600) + x2 / S(47900160))));
  const S half = x / S(2);
  return (S(1) - half * cos(half) / sin(half)) / x2;
}

}  // namespace lie_detail

template <class S>
SO3<S> SO3<S>::fromMatrix(const Matrix3& R, S tolerance) {
  using std::abs;
  require(R.allFinite(), "SO3::fromMatrix: matrix has NaN or infinite entries:\n", R);
  const S orthogonality = (R.transpose() * R - Matrix3::Identity()).norm();
  const S det = R.determinant();
  require(orthogonality <= tolerance && abs(det - S(1)) <= tolerance,
          "SO3::fromMatrix: not a rotation (||R^T R - I|| = ", orthogonality, ", det = ", det,
          ", tolerance ", tolerance, "):\n", R);
  return SO3(R, 0);
}

template <class S>
SO3<S> SO3<S>::projectFromMatrix(const Matrix3& M) {
  require(M.allFinite(), "SO3::projectFromMatrix: matrix has NaN or infinite entries:\n", M);
  Eigen::JacobiSVD<Matrix3> svd(M, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Matrix3 D = Matrix3::Identity();
  if ((svd.matrixU() * svd.matrixV().transpose()).determinant() < S(0)) D(2, 2) = S(-1);
  return SO3(svd.matrixU() * D * svd.matrixV().transpose(), 0);
}

template <class S>
SO3<S> SO3<S>::fromQuaternion(const Quaternion& q) {
  const S n = q.norm();
  require(q.coeffs().allFinite() && n > S(1e-12),
          "SO3::fromQuaternion: quaternion must be finite and non-zero, got (w x y z) = ", q.w(), " ",
          q.x(), " ", q.y(), " ", q.z());
  return SO3(q.normalized().toRotationMatrix(), 0);
}

template <class S>
SO3<S> SO3<S>::fromAngleAxis(S angle, const Vector3& axis) {
  const S n = axis.norm();
  require(std::isfinite(static_cast<double>(angle)) && axis.allFinite() && n > S(1e-12),
          "SO3::fromAngleAxis: need a finite angle and a finite non-zero axis, got angle ", angle,
          " axis ", axis.transpose());
  return exp(axis * (angle / n));
}

template <class S>
SO3<S> SO3<S>::rotX(S angle) {
  return exp(Vector3(angle, S(0), S(0)));
}
template <class S>
SO3<S> SO3<S>::rotY(S angle) {
  return exp(Vector3(S(0), angle, S(0)));
}
template <class S>
SO3<S> SO3<S>::rotZ(S angle) {
  return exp(Vector3(S(0), S(0), angle));
}

template <class S>
SO3<S> SO3<S>::fromRpy(S roll, S pitch, S yaw) {
  return rotZ(yaw) * rotY(pitch) * rotX(roll);
}

template <class S>
typename SO3<S>::Matrix3 SO3<S>::hat(const Vector3& w) {
  Matrix3 W;
  W << S(0), -w.z(), w.y(),  //
      w.z(), S(0), -w.x(),   //
      -w.y(), w.x(), S(0);
  return W;
}

template <class S>
typename SO3<S>::Vector3 SO3<S>::vee(const Matrix3& W) {
  return Vector3(W(2, 1) - W(1, 2), W(0, 2) - W(2, 0), W(1, 0) - W(0, 1)) / S(2);
}

template <class S>
SO3<S> SO3<S>::exp(const Tangent& w) {
  const S theta = w.norm();
  const Matrix3 W = hat(w);
  return SO3(Matrix3::Identity() + lie_detail::sinc(theta) * W +
                 lie_detail::oneMinusCosOverX2(theta) * (W * W),
             0);
}

template <class S>
typename SO3<S>::Tangent SO3<S>::log() const {
  using std::atan2, std::abs;
  // Through the quaternion: atan2 keeps full precision near 0 and near pi.
  Quaternion q(R_);
  if (q.w() < S(0)) q.coeffs() = -q.coeffs();
  const Vector3 v = q.vec();
  const S n = v.norm();
  const S w = q.w();
  if (n < S(1e-4)) {
    // 2 atan(n / w) / n = (2 / w) (1 - n^2 / (3 w^2) + ...), w ~ 1 here
    return (S(2) / w) * (S(1) - n * n / (S(3) * w * w)) * v;
  }
  return (S(2) * atan2(n, w) / n) * v;
}

template <class S>
typename SO3<S>::Matrix3 SO3<S>::leftJacobian(const Tangent& w) {
  const S theta = w.norm();
  const Matrix3 W = hat(w);
  return Matrix3::Identity() + lie_detail::oneMinusCosOverX2(theta) * W +
         lie_detail::xMinusSinOverX3(theta) * (W * W);
}

template <class S>
typename SO3<S>::Matrix3 SO3<S>::leftJacobianInverse(const Tangent& w) {
  const S theta = w.norm();
  const Matrix3 W = hat(w);
  return Matrix3::Identity() - S(0.5) * W + lie_detail::jacobianInverseCoeff(theta) * (W * W);
}

template <class S>
SO3<S> SO3<S>::interpolate(const SO3& other, S t) const {
  return *this * exp(t * (inverse() * other).log());
}

template <class S>
typename SO3<S>::Quaternion SO3<S>::quaternion() const {
  Quaternion q(R_);
  q.normalize();
  return q;
}

template <class S>
void SO3<S>::normalize() {
  R_ = Quaternion(R_).normalized().toRotationMatrix();
}

}  // namespace poseservo
