#pragma once
// Template bodies of SE3. Included by se3.hpp.

#include <cmath>

namespace poseservo {
namespace lie_detail {

/// (x^2 + 2 cos(x) - 2) / (2 x^4)
template <class S>
S se3QuadraticCoeff(S x) {
  using std::abs, std::cos;
  const S x2 = x * x;
  if (abs(x) < S(0.25))
    return S(1) / S(24) -
           x2 * (S(1) / S(720) - x2 * (S(1) / S(40320) - x2 * (S(1) / S(3628800) - x2 / S(479001600))));
  return (x2 + S(2) * cos(x) - S(2)) / (S(2) * x2 * x2);
}

/// (2 x - 3 sin(x) + x cos(x)) / (2 x^5)
template <class S>
S se3QuarticCoeff(S x) {
  using std::abs, std::cos, std::sin;
  const S x2 = x * x;
  if (abs(x) < S(0.5))
    return S(1) / S(120) -
           x2 * (S(1) / S(2520) -
                 x2 * (S(1) / S(120960) -
                       x2 * (S(1) / S(9979200) - x2 * (S(5) / S(6227020800.0) - x2 * S(6) / S(1307674368000.0)))));
  return (S(2) * x - S(3) * sin(x) + x * cos(x)) / (S(2) * x2 * x2 * x);
}

/// Barfoot's Q(v, w): the off-diagonal block of the SE(3) left Jacobian.
template <class S>
Eigen::Matrix<S, 3, 3> se3JacobianQ(const Eigen::Matrix<S, 3, 1>& v, const Eigen::Matrix<S, 3, 1>& w) {
  using Matrix3 = Eigen::Matrix<S, 3, 3>;
  const S theta = w.norm();
  const Matrix3 V = SO3<S>::hat(v);
  const Matrix3 W = SO3<S>::hat(w);
  const Matrix3 WV = W * V;
  const Matrix3 VW = V * W;
  const Matrix3 WVW = WV * W;
  return S(0.5) * V + xMinusSinOverX3(theta) * (WV + VW + WVW) +
         se3QuadraticCoeff(theta) * (W * WV + VW * W - S(3) * WVW) +
         se3QuarticCoeff(theta) * (WVW * W + W * WVW);
}

}  // namespace lie_detail

template <class S>
SE3<S> SE3<S>::fromMatrix(const Matrix4& M, S tolerance) {
  using std::abs;
  require(M.allFinite(), "SE3::fromMatrix: matrix has NaN or infinite entries:\n", M);
  const S bottom = (M.template block<1, 4>(3, 0) - Eigen::Matrix<S, 1, 4>(0, 0, 0, 1)).norm();
  require(bottom <= tolerance, "SE3::fromMatrix: last row must be [0 0 0 1]:\n", M);
  return SE3(Rotation::fromMatrix(M.template block<3, 3>(0, 0), tolerance),
             M.template block<3, 1>(0, 3));
}

template <class S>
SE3<S> SE3<S>::exp(const Tangent& xi) {
  // Shares the trigonometric coefficients between R = exp(w) and t = Jl(w) v, and applies
  // W and W^2 as cross products instead of 3x3 products.
  const Vector3 v = xi.template head<3>();
  const Vector3 w = xi.template tail<3>();
  const S theta = w.norm();
  const S a = lie_detail::sinc(theta);
  const S b = lie_detail::oneMinusCosOverX2(theta);
  const S c = lie_detail::xMinusSinOverX3(theta);
  const Vector3 wxv = w.cross(v);
  Matrix3 W2 = w * w.transpose();
  W2.diagonal().array() -= theta * theta;
  const Matrix3 R = Matrix3::Identity() + a * Rotation::hat(w) + b * W2;
  return SE3(Rotation::fromMatrixUnchecked(R), v + b * wxv + c * w.cross(wxv));
}

template <class S>
typename SE3<S>::Tangent SE3<S>::log() const {
  Tangent xi;
  const Vector3 w = R_.log();
  const Vector3 wxt = w.cross(t_);
  xi.template head<3>() = t_ - S(0.5) * wxt + lie_detail::jacobianInverseCoeff(w.norm()) * w.cross(wxt);
  xi.template tail<3>() = w;
  return xi;
}

template <class S>
typename SE3<S>::Matrix4 SE3<S>::hat(const Tangent& xi) {
  Matrix4 X = Matrix4::Zero();
  X.template block<3, 3>(0, 0) = Rotation::hat(xi.template tail<3>());
  X.template block<3, 1>(0, 3) = xi.template head<3>();
  return X;
}

template <class S>
typename SE3<S>::Tangent SE3<S>::vee(const Matrix4& X) {
  Tangent xi;
  xi.template head<3>() = X.template block<3, 1>(0, 3);
  xi.template tail<3>() = Rotation::vee(X.template block<3, 3>(0, 0));
  return xi;
}

template <class S>
typename SE3<S>::Matrix6 SE3<S>::leftJacobian(const Tangent& xi) {
  const Vector3 v = xi.template head<3>();
  const Vector3 w = xi.template tail<3>();
  const Matrix3 Jl = Rotation::leftJacobian(w);
  Matrix6 J;
  J << Jl, lie_detail::se3JacobianQ(v, w), Matrix3::Zero(), Jl;
  return J;
}

template <class S>
typename SE3<S>::Matrix6 SE3<S>::leftJacobianInverse(const Tangent& xi) {
  const Vector3 v = xi.template head<3>();
  const Vector3 w = xi.template tail<3>();
  const Matrix3 JlInv = Rotation::leftJacobianInverse(w);
  Matrix6 J;
  J << JlInv, -JlInv * lie_detail::se3JacobianQ(v, w) * JlInv, Matrix3::Zero(), JlInv;
  return J;
}

template <class S>
typename SE3<S>::Matrix6 SE3<S>::adjoint() const {
  Matrix6 Ad;
  const Matrix3& R = R_.matrix();
  Ad << R, Rotation::hat(t_) * R, Matrix3::Zero(), R;
  return Ad;
}

template <class S>
typename SE3<S>::Matrix4 SE3<S>::matrix() const {
  Matrix4 M = Matrix4::Identity();
  M.template block<3, 3>(0, 0) = R_.matrix();
  M.template block<3, 1>(0, 3) = t_;
  return M;
}

template <class S>
typename SE3<S>::Isometry SE3<S>::isometry() const {
  Isometry X = Isometry::Identity();
  X.linear() = R_.matrix();
  X.translation() = t_;
  return X;
}

template <class S>
void SE3<S>::requireFinite(const char* what) const {
  require(allFinite(), what, ": pose has NaN or infinite entries:\n", matrix());
}

}  // namespace poseservo
