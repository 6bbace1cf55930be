#include <cmath>

#include <gtest/gtest.h>

#include "poseservo/core/so3.hpp"
#include "support/lie_test_utils.hpp"

namespace poseservo {
namespace {

using Vector3 = Eigen::Vector3d;
using Matrix3 = Eigen::Matrix3d;
constexpr double kPi = 3.14159265358979323846;

TEST(SO3, HatVeeRoundTripAndCrossProduct) {
  const Vector3 w(0.3, -1.2, 2.5), v(-0.7, 0.1, 0.4);
  EXPECT_TRUE(SO3d::vee(SO3d::hat(w)).isApprox(w));
  EXPECT_TRUE((SO3d::hat(w) * v).isApprox(w.cross(v)));
  EXPECT_TRUE((SO3d::hat(w) + SO3d::hat(w).transpose()).isZero());
}

TEST(SO3, ExpMatchesEigenAngleAxis) {
  for (const Vector3& w : test::rotationVectorCases()) {
    const double angle = w.norm();
    const Matrix3 expected =
        angle > 0 ? Eigen::AngleAxisd(angle, w / angle).toRotationMatrix() : Matrix3::Identity();
    EXPECT_TRUE(SO3d::exp(w).matrix().isApprox(expected, 1e-14)) << "w = " << w.transpose();
  }
}

TEST(SO3, ExpIsARotation) {
  for (const Vector3& w : test::rotationVectorCases()) {
    const Matrix3 R = SO3d::exp(w).matrix();
    EXPECT_NEAR((R.transpose() * R - Matrix3::Identity()).norm(), 0.0, 1e-14);
    EXPECT_NEAR(R.determinant(), 1.0, 1e-14);
  }
}

TEST(SO3, LogInvertsExpIncludingNearZeroAndPi) {
  for (const Vector3& w : test::rotationVectorCases()) {
    const Vector3 back = SO3d::exp(w).log();
    // Relative accuracy near 0; near pi the angle is what a rotation can carry (eps / angle gap).
    EXPECT_LT((back - w).norm(), 1e-14 + 1e-12 * w.norm()) << "w = " << w.transpose();
  }
}

TEST(SO3, LogAtExactlyPiGivesAngle) {
  for (const Vector3& axis : {Vector3(1, 0, 0), Vector3(0, 1, 0), Vector3(1, 1, 1).normalized()}) {
    const Vector3 w = SO3d::fromMatrixUnchecked(Eigen::AngleAxisd(kPi, axis).toRotationMatrix()).log();
    EXPECT_NEAR(w.norm(), kPi, 1e-12);
    EXPECT_NEAR(std::abs(w.normalized().dot(axis)), 1.0, 1e-12);
  }
}

TEST(SO3, ExpOfLogOfRandomRotations) {
  for (int i = 0; i < 200; ++i) {
    const SO3d R = SO3d::fromQuaternion(Eigen::Quaterniond::UnitRandom());
    EXPECT_TRUE(SO3d::exp(R.log()).isApprox(R, 1e-13));
    EXPECT_LE(R.log().norm(), kPi + 1e-15);
  }
}

// Left Jacobian: exp(w + d) = exp(Jl d) exp(w). Central differences of a small log.
TEST(SO3, LeftAndRightJacobiansMatchFiniteDifferences) {
  const double h = 1e-6;
  for (const Vector3& w : test::rotationVectorCases()) {
    Matrix3 left_fd, right_fd;
    const SO3d R = SO3d::exp(w);
    for (int i = 0; i < 3; ++i) {
      const Vector3 d = h * Vector3::Unit(i);
      const SO3d plus = SO3d::exp(w + d), minus = SO3d::exp(w - d);
      left_fd.col(i) = ((plus * R.inverse()).log() - (minus * R.inverse()).log()) / (2 * h);
      right_fd.col(i) = ((R.inverse() * plus).log() - (R.inverse() * minus).log()) / (2 * h);
    }
    EXPECT_TRUE(SO3d::leftJacobian(w).isApprox(left_fd, 1e-8)) << "w = " << w.transpose();
    EXPECT_TRUE(SO3d::rightJacobian(w).isApprox(right_fd, 1e-8)) << "w = " << w.transpose();
  }
}

// d log(exp(d) R) / dd = Jl^-1(log R), away from the cut at pi where log jumps.
TEST(SO3, InverseJacobiansMatchFiniteDifferencesOfLog) {
  const double h = 1e-6;
  for (const Vector3& w : test::rotationVectorCases()) {
    if (w.norm() > kPi - 1e-2) continue;
    const SO3d R = SO3d::exp(w);
    Matrix3 left_fd, right_fd;
    for (int i = 0; i < 3; ++i) {
      const Vector3 d = h * Vector3::Unit(i);
      left_fd.col(i) = ((SO3d::exp(d) * R).log() - (SO3d::exp(-d) * R).log()) / (2 * h);
      right_fd.col(i) = ((R * SO3d::exp(d)).log() - (R * SO3d::exp(-d)).log()) / (2 * h);
    }
    EXPECT_TRUE(SO3d::leftJacobianInverse(w).isApprox(left_fd, 1e-7)) << "w = " << w.transpose();
    EXPECT_TRUE(SO3d::rightJacobianInverse(w).isApprox(right_fd, 1e-7)) << "w = " << w.transpose();
  }
}

TEST(SO3, JacobianIdentities) {
  for (const Vector3& w : test::rotationVectorCases()) {
    const Matrix3 Jl = SO3d::leftJacobian(w), Jr = SO3d::rightJacobian(w);
    EXPECT_TRUE((SO3d::leftJacobianInverse(w) * Jl).isApprox(Matrix3::Identity(), 1e-12));
    EXPECT_TRUE((SO3d::rightJacobianInverse(w) * Jr).isApprox(Matrix3::Identity(), 1e-12));
    EXPECT_TRUE(Jl.isApprox(SO3d::exp(w).matrix() * Jr, 1e-13));  // Jl = R Jr
    EXPECT_TRUE((Jl * w).isApprox(w) || w.isZero());              // w is an eigenvector
  }
}

// The series branches must agree with the closed forms evaluated in extended precision.
TEST(SO3, SeriesAndClosedFormsAgreeAtTheSwitchPoints) {
  for (double angle : {9.99e-4, 1.001e-3, 0.0999, 0.1001, 0.2499, 0.2501}) {
    const Vector3 w = angle * Vector3(1, 2, 3).normalized();
    const Eigen::Matrix<long double, 3, 1> wl = w.cast<long double>();
    const Matrix3 Jl_ld = SO3<long double>::leftJacobian(wl).cast<double>();
    const Matrix3 JlInv_ld = SO3<long double>::leftJacobianInverse(wl).cast<double>();
    EXPECT_TRUE(SO3d::leftJacobian(w).isApprox(Jl_ld, 1e-14)) << angle;
    EXPECT_TRUE(SO3d::leftJacobianInverse(w).isApprox(JlInv_ld, 1e-14)) << angle;
    EXPECT_TRUE(SO3d::exp(w).matrix().isApprox(SO3<long double>::exp(wl).matrix().cast<double>(), 1e-15));
  }
}

TEST(SO3, AdjointMovesTangentVectorsAcross) {
  const SO3d R = SO3d::exp(Vector3(0.4, -0.2, 1.1));
  const Vector3 w(-0.3, 0.8, 0.25);
  EXPECT_TRUE((R * SO3d::exp(w) * R.inverse()).isApprox(SO3d::exp(R.adjoint() * w), 1e-14));
}

TEST(SO3, CompositionInverseAndAction) {
  const SO3d A = SO3d::exp(Vector3(0.1, 0.2, 0.3)), B = SO3d::exp(Vector3(-1.0, 0.5, 0.2));
  EXPECT_TRUE((A * A.inverse()).isApprox(SO3d(), 1e-15));
  EXPECT_TRUE(((A * B) * B.inverse()).isApprox(A, 1e-15));
  const Vector3 p(1, 2, 3);
  EXPECT_TRUE(((A * B) * p).isApprox(A * (B * p)));
}

TEST(SO3, InterpolationIsGeodesic) {
  const SO3d A = SO3d::exp(Vector3(0.1, 0.2, 0.3)), B = SO3d::exp(Vector3(-1.0, 0.5, 0.2));
  EXPECT_TRUE(A.interpolate(B, 0.0).isApprox(A, 1e-14));
  EXPECT_TRUE(A.interpolate(B, 1.0).isApprox(B, 1e-14));
  const double total = A.angularDistance(B);
  EXPECT_NEAR(A.angularDistance(A.interpolate(B, 0.25)), 0.25 * total, 1e-12);
  EXPECT_NEAR(A.interpolate(B, 0.25).angularDistance(B), 0.75 * total, 1e-12);
}

TEST(SO3, QuaternionAndRpyConversions) {
  for (int i = 0; i < 50; ++i) {
    const Eigen::Quaterniond q = Eigen::Quaterniond::UnitRandom();
    const SO3d R = SO3d::fromQuaternion(q);
    EXPECT_NEAR(std::abs(R.quaternion().dot(q)), 1.0, 1e-14);
  }
  const double r = 0.3, p = -0.7, y = 1.9;
  const Matrix3 expected = (Eigen::AngleAxisd(y, Vector3::UnitZ()) * Eigen::AngleAxisd(p, Vector3::UnitY()) *
                            Eigen::AngleAxisd(r, Vector3::UnitX()))
                               .toRotationMatrix();
  EXPECT_TRUE(SO3d::fromRpy(r, p, y).matrix().isApprox(expected, 1e-15));
  // URDF's -pi/2 about x maps y to -z.
  EXPECT_TRUE((SO3d::fromRpy(-kPi / 2, 0, 0) * Vector3::UnitY()).isApprox(-Vector3::UnitZ(), 1e-15));
}

TEST(SO3, RejectsBadInput) {
  Matrix3 scaled = 1.01 * Matrix3::Identity();
  EXPECT_THROW(SO3d::fromMatrix(scaled), InvalidArgument);
  Matrix3 reflection = Matrix3::Identity();
  reflection(2, 2) = -1;
  EXPECT_THROW(SO3d::fromMatrix(reflection), InvalidArgument);
  Matrix3 nan = Matrix3::Identity();
  nan(0, 1) = std::nan("");
  EXPECT_THROW(SO3d::fromMatrix(nan), InvalidArgument);
  EXPECT_THROW(SO3d::fromQuaternion(Eigen::Quaterniond(0, 0, 0, 0)), InvalidArgument);
  EXPECT_THROW(SO3d::fromAngleAxis(1.0, Vector3::Zero()), InvalidArgument);
  try {
    SO3d::fromMatrix(scaled);
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("det"), std::string::npos) << e.what();
  }
}

TEST(SO3, ProjectionAndNormalizationRestoreOrthonormality) {
  const SO3d R = SO3d::exp(Vector3(0.3, 0.2, -0.9));
  Matrix3 noisy = R.matrix();
  noisy(0, 0) += 1e-3;
  noisy(1, 2) -= 2e-3;
  const SO3d projected = SO3d::projectFromMatrix(noisy);
  EXPECT_NO_THROW(SO3d::fromMatrix(projected.matrix(), 1e-12));
  EXPECT_LT(projected.angularDistance(R), 3e-3);
  SO3d drifted = SO3d::fromMatrixUnchecked(noisy);
  drifted.normalize();
  EXPECT_NO_THROW(SO3d::fromMatrix(drifted.matrix(), 1e-12));
}

TEST(SO3, FloatInstantiationWorks) {
  const Eigen::Vector3f w(0.2f, -0.4f, 0.1f);
  EXPECT_TRUE(SO3<float>::exp(w).log().isApprox(w, 1e-5f));
  EXPECT_TRUE(SO3d::exp(w.cast<double>()).cast<float>().isApprox(SO3<float>::exp(w), 1e-6f));
}

}  // namespace
}  // namespace poseservo
