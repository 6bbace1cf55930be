#include <cmath>

#include <gtest/gtest.h>
#include <unsupported/Eigen/MatrixFunctions>

#include "poseservo/core/se3.hpp"
#include "support/lie_test_utils.hpp"

namespace poseservo {
namespace {

using Vector3 = Eigen::Vector3d;
using Vector6 = Eigen::Matrix<double, 6, 1>;
using Matrix4 = Eigen::Matrix4d;
using Matrix6 = Eigen::Matrix<double, 6, 6>;
constexpr double kPi = 3.14159265358979323846;

SE3d randomPose() {
  return SE3d(SO3d::fromQuaternion(Eigen::Quaterniond::UnitRandom()), Vector3::Random());
}

TEST(SE3, ExpMatchesMatrixExponentialOfHat) {
  for (const Vector6& xi : test::twistCases()) {
    const Matrix4 expected = SE3d::hat(xi).exp();
    EXPECT_TRUE(SE3d::exp(xi).matrix().isApprox(expected, 1e-12)) << "xi = " << xi.transpose();
  }
}

TEST(SE3, HatVeeRoundTrip) {
  Vector6 xi;
  xi << 1, -2, 3, 0.1, 0.2, -0.3;
  EXPECT_TRUE(SE3d::vee(SE3d::hat(xi)).isApprox(xi));
}

TEST(SE3, LogInvertsExp) {
  for (const Vector6& xi : test::twistCases()) {
    const Vector6 back = SE3d::exp(xi).log();
    EXPECT_LT((back - xi).norm(), 1e-12 * (1 + xi.norm()) * (xi.tail<3>().norm() > 3.1 ? 1e3 : 1))
        << "xi = " << xi.transpose();
  }
  for (int i = 0; i < 200; ++i) {
    const SE3d X = randomPose();
    EXPECT_TRUE(SE3d::exp(X.log()).isApprox(X, 1e-12));
  }
}

TEST(SE3, JacobiansMatchFiniteDifferences) {
  const double h = 1e-6;
  for (const Vector6& xi : test::twistCases()) {
    const SE3d X = SE3d::exp(xi);
    Matrix6 left_fd, right_fd;
    for (int i = 0; i < 6; ++i) {
      const Vector6 d = h * Vector6::Unit(i);
      const SE3d plus = SE3d::exp(xi + d), minus = SE3d::exp(xi - d);
      left_fd.col(i) = ((plus * X.inverse()).log() - (minus * X.inverse()).log()) / (2 * h);
      right_fd.col(i) = ((X.inverse() * plus).log() - (X.inverse() * minus).log()) / (2 * h);
    }
    EXPECT_TRUE(SE3d::leftJacobian(xi).isApprox(left_fd, 1e-7)) << "xi = " << xi.transpose();
    EXPECT_TRUE(SE3d::rightJacobian(xi).isApprox(right_fd, 1e-7)) << "xi = " << xi.transpose();
  }
}

TEST(SE3, InverseJacobiansMatchFiniteDifferencesOfLog) {
  const double h = 1e-6;
  for (const Vector6& xi : test::twistCases()) {
    if (xi.tail<3>().norm() > kPi - 1e-2) continue;  // log jumps at pi
    const SE3d X = SE3d::exp(xi);
    Matrix6 left_fd, right_fd;
    for (int i = 0; i < 6; ++i) {
      const Vector6 d = h * Vector6::Unit(i);
      left_fd.col(i) = ((SE3d::exp(d) * X).log() - (SE3d::exp(-d) * X).log()) / (2 * h);
      right_fd.col(i) = ((X * SE3d::exp(d)).log() - (X * SE3d::exp(-d)).log()) / (2 * h);
    }
    EXPECT_TRUE(SE3d::leftJacobianInverse(xi).isApprox(left_fd, 1e-6)) << "xi = " << xi.transpose();
    EXPECT_TRUE(SE3d::rightJacobianInverse(xi).isApprox(right_fd, 1e-6)) << "xi = " << xi.transpose();
  }
}

TEST(SE3, JacobianIdentities) {
  for (const Vector6& xi : test::twistCases()) {
    const Matrix6 Jl = SE3d::leftJacobian(xi), Jr = SE3d::rightJacobian(xi);
    EXPECT_TRUE((SE3d::leftJacobianInverse(xi) * Jl).isApprox(Matrix6::Identity(), 1e-11));
    EXPECT_TRUE((SE3d::rightJacobianInverse(xi) * Jr).isApprox(Matrix6::Identity(), 1e-11));
    EXPECT_TRUE(Jl.isApprox(SE3d::exp(xi).adjoint() * Jr, 1e-12));  // Jl = Ad(exp xi) Jr
  }
}

TEST(SE3, SeriesAndClosedFormsAgreeAtTheSwitchPoints) {
  for (double angle : {0.0999, 0.1001, 0.2499, 0.2501, 0.4999, 0.5001}) {
    Vector6 xi;
    xi << 0.3, -0.2, 0.5, angle * Vector3(1, -2, 3).normalized();
    const Eigen::Matrix<long double, 6, 1> xl = xi.cast<long double>();
    EXPECT_TRUE(SE3d::leftJacobian(xi).isApprox(SE3<long double>::leftJacobian(xl).cast<double>(), 1e-14))
        << angle;
    EXPECT_TRUE(SE3d::leftJacobianInverse(xi).isApprox(
        SE3<long double>::leftJacobianInverse(xl).cast<double>(), 1e-14))
        << angle;
  }
}

TEST(SE3, AdjointConjugatesTwists) {
  for (int i = 0; i < 50; ++i) {
    const SE3d X = randomPose();
    Vector6 xi = Vector6::Random() * 0.5;
    EXPECT_TRUE((X * SE3d::exp(xi) * X.inverse()).isApprox(SE3d::exp(X.adjoint() * xi), 1e-12));
    // Ad is a homomorphism.
    const SE3d Y = randomPose();
    EXPECT_TRUE((X * Y).adjoint().isApprox(X.adjoint() * Y.adjoint(), 1e-12));
    EXPECT_TRUE(X.inverse().adjoint().isApprox(X.adjoint().inverse(), 1e-10));
  }
}

TEST(SE3, FrameNamingComposesAsWritten) {
  // X_AB: B in A. A point known in C is mapped to A by X_AC = X_AB * X_BC.
  const SE3d X_AB = randomPose(), X_BC = randomPose();
  const Vector3 p_C(0.1, -0.4, 2.0);
  const SE3d X_AC = X_AB * X_BC;
  EXPECT_TRUE((X_AC * p_C).isApprox(X_AB * (X_BC * p_C)));
  EXPECT_TRUE((X_AC.inverse() * (X_AC * p_C)).isApprox(p_C));
  EXPECT_TRUE((X_AC.matrix()).isApprox(X_AB.matrix() * X_BC.matrix()));
  // The origin of B expressed in A is the translation of X_AB.
  EXPECT_TRUE((X_AB * Vector3::Zero()).isApprox(X_AB.translation()));
}

TEST(SE3, ConversionsRoundTrip) {
  const SE3d X = randomPose();
  EXPECT_TRUE(SE3d::fromMatrix(X.matrix()).isApprox(X, 1e-14));
  EXPECT_TRUE(SE3d::fromIsometry(X.isometry()).isApprox(X, 1e-14));
  EXPECT_TRUE(SE3d::fromQuaternion(X.quaternion(), X.translation()).isApprox(X, 1e-14));
  EXPECT_TRUE(X.cast<float>().cast<double>().isApprox(X, 1e-6));
}

TEST(SE3, InterpolationFollowsTheGeodesic) {
  const SE3d A = randomPose(), B = randomPose();
  EXPECT_TRUE(A.interpolate(B, 0).isApprox(A, 1e-12));
  EXPECT_TRUE(A.interpolate(B, 1).isApprox(B, 1e-12));
  const SE3d mid = A.interpolate(B, 0.5);
  // Halfway: the relative motion from A to mid equals that from mid to B.
  EXPECT_TRUE((A.inverse() * mid).isApprox(mid.inverse() * B, 1e-10));
}

TEST(SE3, RejectsBadInput) {
  Matrix4 M = Matrix4::Identity();
  M(3, 0) = 0.5;
  EXPECT_THROW(SE3d::fromMatrix(M), InvalidArgument);
  M = Matrix4::Identity();
  M(0, 0) = 2;
  EXPECT_THROW(SE3d::fromMatrix(M), InvalidArgument);
  SE3d X;
  X.translation().x() = std::nan("");
  EXPECT_FALSE(X.allFinite());
  try {
    X.requireFinite("X_CO from the localizer");
    FAIL() << "expected a throw";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("X_CO from the localizer"), std::string::npos);
  }
}

}  // namespace
}  // namespace poseservo
