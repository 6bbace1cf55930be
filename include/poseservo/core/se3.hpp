#pragma once
/// SE(3), rigid transforms. Naming: X_AB is the pose of frame B in frame A, so
/// X_AC = X_AB * X_BC and p_A = X_AB * p_B.
///
/// Twists are 6-vectors xi = [v; w] (linear part first, as in Pinocchio and Crocoddyl).
/// exp(xi) = [exp(w), Jl(w) v; 0, 1]. Jacobians use the convention
///   exp(xi + d) ~= exp(Jl(xi) d) exp(xi) ~= exp(xi) exp(Jr(xi) d).

#include "poseservo/core/so3.hpp"

namespace poseservo {

template <class Scalar_>
class SE3 {
 public:
  using Scalar = Scalar_;
  using Vector3 = Eigen::Matrix<Scalar, 3, 1>;
  using Vector6 = Eigen::Matrix<Scalar, 6, 1>;
  using Matrix3 = Eigen::Matrix<Scalar, 3, 3>;
  using Matrix4 = Eigen::Matrix<Scalar, 4, 4>;
  using Matrix6 = Eigen::Matrix<Scalar, 6, 6>;
  using Quaternion = Eigen::Quaternion<Scalar>;
  using Isometry = Eigen::Transform<Scalar, 3, Eigen::Isometry>;
  using Rotation = SO3<Scalar>;
  using Tangent = Vector6;

  /// Identity.
  SE3() : t_(Vector3::Zero()) {}
  SE3(const Rotation& R, const Vector3& t) : R_(R), t_(t) {}

  static SE3 identity() { return SE3(); }
  static SE3 fromTranslation(const Vector3& t) { return SE3(Rotation(), t); }
  /// From a 4x4 homogeneous matrix; throws InvalidArgument if the rotation block is not a
  /// rotation or the last row is not [0 0 0 1].
  static SE3 fromMatrix(const Matrix4& M, Scalar tolerance = Scalar(1e-6));
  static SE3 fromIsometry(const Isometry& X) {
    return SE3(Rotation::fromMatrixUnchecked(X.linear()), X.translation());
  }
  /// Quaternion (normalised; throws if zero) and translation.
  static SE3 fromQuaternion(const Quaternion& q, const Vector3& t) {
    return SE3(Rotation::fromQuaternion(q), t);
  }

  /// Exponential map of a twist [v; w].
  static SE3 exp(const Tangent& xi);
  /// Logarithm, [v; w] with |w| in [0, pi].
  Tangent log() const;

  /// xi^ : the 4x4 matrix [w^, v; 0, 0].
  static Matrix4 hat(const Tangent& xi);
  /// Inverse of hat.
  static Tangent vee(const Matrix4& Xi);

  /// Left and right Jacobians of exp and their inverses (6x6, [v; w] ordering).
  static Matrix6 leftJacobian(const Tangent& xi);
  static Matrix6 leftJacobianInverse(const Tangent& xi);
  static Matrix6 rightJacobian(const Tangent& xi) { return leftJacobian(-xi); }
  static Matrix6 rightJacobianInverse(const Tangent& xi) { return leftJacobianInverse(-xi); }

  /// Adjoint: X exp(xi) X^-1 = exp(Ad_X xi); Ad = [R, t^ R; 0, R].
  Matrix6 adjoint() const;

  SE3 inverse() const {
    const Matrix3 Rt = R_.matrix().transpose();
    return SE3(Rotation::fromMatrixUnchecked(Rt), -(Rt * t_));
  }
  SE3 operator*(const SE3& other) const { return SE3(R_ * other.R_, R_ * other.t_ + t_); }
  SE3& operator*=(const SE3& other) { return *this = *this * other; }
  /// Transforms a point: p_A = X_AB * p_B.
  Vector3 operator*(const Vector3& p) const { return R_ * p + t_; }

  /// Geodesic interpolation on SE(3): this at t = 0, other at t = 1.
  SE3 interpolate(const SE3& other, Scalar t) const {
    return *this * exp(t * (inverse() * other).log());
  }

  const Rotation& rotation() const { return R_; }
  const Matrix3& rotationMatrix() const { return R_.matrix(); }
  const Vector3& translation() const { return t_; }
  Vector3& translation() { return t_; }
  void setRotation(const Rotation& R) { R_ = R; }
  Matrix4 matrix() const;
  Isometry isometry() const;
  Quaternion quaternion() const { return R_.quaternion(); }

  bool allFinite() const { return R_.allFinite() && t_.allFinite(); }
  bool isApprox(const SE3& other, Scalar precision = Eigen::NumTraits<Scalar>::dummy_precision()) const {
    return R_.isApprox(other.R_, precision) && t_.isApprox(other.t_, precision);
  }
  /// Throws InvalidArgument naming `what` if the pose has NaN or infinite entries.
  void requireFinite(const char* what) const;

  template <class NewScalar>
  SE3<NewScalar> cast() const {
    return SE3<NewScalar>(R_.template cast<NewScalar>(), t_.template cast<NewScalar>());
  }

 private:
  Rotation R_;
  Vector3 t_;
};

using SE3d = SE3<double>;

extern template class SE3<double>;
extern template class SE3<float>;

}  // namespace poseservo

#include "poseservo/core/se3.hxx"
