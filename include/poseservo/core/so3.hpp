#pragma once
/// SO(3), the group of 3D rotations, stored as a rotation matrix.
///
/// Tangent vectors are rotation vectors w (axis * angle). exp/log are numerically safe near 0
/// and near pi. Jacobians follow the usual convention (Barfoot, "State Estimation for Robotics"):
///   exp(w + dw) ~= exp(Jl(w) dw) exp(w) ~= exp(w) exp(Jr(w) dw).

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace poseservo {

template <class Scalar_>
class SO3 {
 public:
  using Scalar = Scalar_;
  using Vector3 = Eigen::Matrix<Scalar, 3, 1>;
  using Matrix3 = Eigen::Matrix<Scalar, 3, 3>;
  using Quaternion = Eigen::Quaternion<Scalar>;
  using Tangent = Vector3;

  /// Identity rotation.
  SO3() : R_(Matrix3::Identity()) {}

  /// From a rotation matrix; throws InvalidArgument unless R is orthonormal with det +1
  /// (within `tolerance` on ||R^T R - I|| and on |det - 1|) and finite.
  static SO3 fromMatrix(const Matrix3& R, Scalar tolerance = Scalar(1e-6));
  /// From a rotation matrix the caller guarantees to be a rotation (no check).
  static SO3 fromMatrixUnchecked(const Matrix3& R) { return SO3(R, 0); }
  /// Nearest rotation to an arbitrary 3x3 matrix (SVD projection); throws if not finite.
  static SO3 projectFromMatrix(const Matrix3& M);
  /// From a quaternion (normalised here); throws InvalidArgument if zero-norm or not finite.
  static SO3 fromQuaternion(const Quaternion& q);
  static SO3 fromAngleAxis(Scalar angle, const Vector3& axis);
  /// Rotations about the x, y and z axes.
  static SO3 rotX(Scalar angle);
  static SO3 rotY(Scalar angle);
  static SO3 rotZ(Scalar angle);
  /// Fixed-axis roll-pitch-yaw as in URDF: R = Rz(yaw) Ry(pitch) Rx(roll).
  static SO3 fromRpy(Scalar roll, Scalar pitch, Scalar yaw);

  /// Exponential map (Rodrigues).
  static SO3 exp(const Tangent& w);
  /// Logarithm: rotation vector with angle in [0, pi].
  Tangent log() const;

  /// w^ : the skew-symmetric matrix with w^ v = w x v.
  static Matrix3 hat(const Vector3& w);
  /// Inverse of hat (reads the skew-symmetric part).
  static Vector3 vee(const Matrix3& W);

  /// Left and right Jacobians of exp and their inverses.
  static Matrix3 leftJacobian(const Tangent& w);
  static Matrix3 leftJacobianInverse(const Tangent& w);
  static Matrix3 rightJacobian(const Tangent& w) { return leftJacobian(-w); }
  static Matrix3 rightJacobianInverse(const Tangent& w) { return leftJacobianInverse(-w); }

  /// Adjoint: Ad_R w = R w (so R exp(w) = exp(Ad_R w) R).
  Matrix3 adjoint() const { return R_; }

  SO3 inverse() const { return SO3(R_.transpose(), 0); }
  SO3 operator*(const SO3& other) const { return SO3(R_ * other.R_, 0); }
  SO3& operator*=(const SO3& other) {
    R_ = R_ * other.R_;
    return *this;
  }
  Vector3 operator*(const Vector3& v) const { return R_ * v; }

  /// Geodesic interpolation: this at t = 0, other at t = 1.
  SO3 interpolate(const SO3& other, Scalar t) const;
  /// Geodesic distance (rotation angle of this^-1 other), in [0, pi].
  Scalar angularDistance(const SO3& other) const { return (inverse() * other).log().norm(); }

  const Matrix3& matrix() const { return R_; }
  Quaternion quaternion() const;
  bool isApprox(const SO3& other, Scalar precision = Eigen::NumTraits<Scalar>::dummy_precision()) const {
    return R_.isApprox(other.R_, precision);
  }
  bool allFinite() const { return R_.allFinite(); }
  /// Re-orthonormalises after many compositions (cheap Gram-Schmidt).
  void normalize();

  template <class NewScalar>
  SO3<NewScalar> cast() const {
    return SO3<NewScalar>::fromMatrixUnchecked(R_.template cast<NewScalar>());
  }

 private:
  SO3(const Matrix3& R, int /*unchecked*/) : R_(R) {}
  Matrix3 R_;
};

using SO3d = SO3<double>;

extern template class SO3<double>;
extern template class SO3<float>;

}  // namespace poseservo

#include "poseservo/core/so3.hxx"
