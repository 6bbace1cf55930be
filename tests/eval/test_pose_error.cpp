// Pose errors against values worked out by hand: exact poses, known offsets and rotations,
// symmetric poses, VSD on constructed depth images, nearest neighbours against brute force.
#include <cmath>
#include <random>

#include <opencv2/core.hpp>

#include "poseservo/dataset/bop.hpp"
#include "poseservo/eval/bop_evaluation.hpp"
#include "poseservo/eval/pose_error.hpp"

namespace poseservo::eval {
namespace {

using Vector3d = Eigen::Vector3d;

// The 8 corners of a 0.2 x 0.1 x 0.3 m box centred at O.
Eigen::Matrix3Xd boxCorners() {
  Eigen::Matrix3Xd p(3, 8);
  for (int i = 0; i < 8; ++i)
    p.col(i) << (i & 1 ? 0.1 : -0.1), (i & 2 ? 0.05 : -0.05), (i & 4 ? 0.15 : -0.15);
  return p;
}

Eigen::Matrix3d K() { return (Eigen::Matrix3d() << 600, 0, 320, 0, 600, 240, 0, 0, 1).finished(); }

TEST(PoseError, ExactPoseIsZero) {
  const SE3d X(SO3d::fromRpy(0.3, -0.2, 1.0), Vector3d(0.05, -0.02, 0.8));
  const auto p = boxCorners();
  EXPECT_EQ(mssd(X, X, p, {}), 0.0);
  EXPECT_EQ(mspd(X, X, p, {}, K()), 0.0);
  EXPECT_LT(add(X, X, p), 1e-15);
  EXPECT_LT(adds(X, X, p, NearestNeighbors(p)), 1e-15);
  EXPECT_LT(rotationError(X, X), 1e-12);
}

TEST(PoseError, TranslationOffsetByHand) {
  const SE3d gt = SE3d::fromTranslation(Vector3d(0, 0, 1.0));
  const SE3d est = SE3d::fromTranslation(Vector3d(0.03, 0.04, 1.0));  // 5 cm sideways
  const auto p = boxCorners();
  EXPECT_NEAR(mssd(est, gt, p, {}), 0.05, 1e-15);
  EXPECT_NEAR(add(est, gt, p), 0.05, 1e-15);
  EXPECT_NEAR(translationError(est, gt), 0.05, 1e-15);
  // MSPD: a point at depth z moves by f * 0.05 / z; the nearest corners (z = 0.85) move most.
  EXPECT_NEAR(mspd(est, gt, p, {}, K()), 600 * 0.05 / 0.85, 1e-9);
}

TEST(PoseError, RotationByHand) {
  // 90 degrees about z: corner (0.1, 0.05) goes to (-0.05, 0.1), a chord of sqrt(2) x radius.
  const SE3d gt = SE3d::fromTranslation(Vector3d(0, 0, 1.0));
  const SE3d est = gt * SE3d(SO3d::rotZ(M_PI / 2), Vector3d::Zero());
  const auto p = boxCorners();
  const double radius = std::sqrt(0.1 * 0.1 + 0.05 * 0.05);
  EXPECT_NEAR(mssd(est, gt, p, {}), std::sqrt(2.0) * radius, 1e-12);
  EXPECT_NEAR(add(est, gt, p), std::sqrt(2.0) * radius, 1e-12);  // every corner has the same radius
  EXPECT_NEAR(rotationError(est, gt), M_PI / 2, 1e-12);
}

TEST(PoseError, SymmetricPosesScoreZero) {
  // A box is symmetric under 180 degrees about each axis; a can under any rotation about z.
  const SE3d gt(SO3d::fromRpy(0.2, 0.1, -0.4), Vector3d(0.01, 0.02, 0.9));
  const SE3d flipped = gt * SE3d(SO3d::rotZ(M_PI), Vector3d::Zero());
  const auto p = boxCorners();
  bop::ModelInfo box;
  Eigen::Matrix4d S = Eigen::Matrix4d::Identity();
  S.topLeftCorner<3, 3>() = SO3d::rotZ(M_PI).matrix();
  box.symmetries_discrete = {S};
  const auto syms = bop::symmetryTransformations(box);
  EXPECT_GT(mssd(flipped, gt, p, {}), 0.1);
  EXPECT_LT(mssd(flipped, gt, p, syms), 1e-12);
  EXPECT_LT(mspd(flipped, gt, p, syms, K()), 1e-9);
  EXPECT_LT(adds(flipped, gt, p, NearestNeighbors(p)), 1e-12);  // ADD-S needs no symmetry list
  EXPECT_GT(add(flipped, gt, p), 0.1);

  bop::ModelInfo can;
  can.symmetries_continuous.push_back({Vector3d::UnitZ(), Vector3d::Zero()});
  Eigen::Matrix3Xd rim(3, 36);
  for (int i = 0; i < 36; ++i)
    rim.col(i) << 0.04 * std::cos(i * M_PI / 18), 0.04 * std::sin(i * M_PI / 18), 0.05;
  const SE3d turned = gt * SE3d(SO3d::rotZ(0.7), Vector3d::Zero());
  // Discretised into 315 steps: the nearest step is at most pi / 315 away: chord 2 r sin(pi / 630).
  EXPECT_LT(mssd(turned, gt, rim, bop::symmetryTransformations(can)),
            2 * 0.04 * std::sin(M_PI / 630) + 1e-12);
  EXPECT_GT(mssd(turned, gt, rim, {}), 0.02);
}

TEST(PoseError, NearestNeighboursMatchBruteForce) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-0.1, 0.1);
  Eigen::Matrix3Xd p(3, 2000);
  for (Eigen::Index i = 0; i < p.cols(); ++i) p.col(i) << u(rng), 0.3 * u(rng), 2 * u(rng);
  const NearestNeighbors index(p);
  for (int k = 0; k < 300; ++k) {
    const Vector3d q(3 * u(rng), 3 * u(rng), 3 * u(rng));  // inside and outside the grid
    const double brute = (p.colwise() - q).colwise().norm().minCoeff();
    EXPECT_DOUBLE_EQ(index.distance(q), brute);
  }
}

TEST(PoseError, VsdOnConstructedDepthImages) {
  const Eigen::Matrix3d k = (Eigen::Matrix3d() << 100, 0, 9.5, 0, 100, 9.5, 0, 0, 1).finished();
  cv::Mat gt(20, 20, CV_32F, cv::Scalar(0)), test(20, 20, CV_32F, cv::Scalar(2.0));
  gt(cv::Rect(5, 5, 10, 10)).setTo(1.0);  // a 10 x 10 square at 1 m in front of a wall at 2 m
  test(cv::Rect(5, 5, 10, 10)).setTo(1.0);
  const std::vector<double> taus{0.01, 0.03};
  // Same pose: no error.
  auto e = vsd(gt, gt, test, k, 0.015, taus);
  EXPECT_EQ(e[0], 0.0);
  EXPECT_EQ(e[1], 0.0);
  // 2 cm behind the true surface along the ray... distances differ by 0.02 |ray|: above tau 0.01 (cost 1)
  // and below tau 0.03 at every pixel of this narrow view (|ray| < 1.01).
  cv::Mat est = gt.clone();
  est(cv::Rect(5, 5, 10, 10)).setTo(1.02);
  test(cv::Rect(5, 5, 10, 10)).setTo(1.02);  // the test sees the estimate's surface, so both are visible
  e = vsd(est, gt, test, k, 0.015, taus);
  EXPECT_EQ(e[0], 1.0);
  EXPECT_EQ(e[1], 0.0);
  // Half of the object hidden by an occluder at 0.5 m: those pixels are invisible in both and do
  // not count; an estimate shifted 5 columns left shares 5 visible columns with the ground truth.
  test(cv::Rect(5, 5, 10, 10)).setTo(1.0);
  test(cv::Rect(10, 5, 5, 10)).setTo(0.5);
  est.setTo(0);
  est(cv::Rect(0, 5, 10, 10)).setTo(1.0);
  e = vsd(est, gt, test, k, 0.015, taus);
  // visib_gt: columns 5-9 (10-14 occluded); visib_est: columns 0-9 (the wall is behind, 0-4 visible).
  // Union 10 columns, intersection 5 columns with distance 0: error = 5 / 10.
  EXPECT_NEAR(e[0], 0.5, 1e-12);
  EXPECT_NEAR(e[1], 0.5, 1e-12);
  // No overlap at all and nothing visible: error 1.
  const cv::Mat none(20, 20, CV_32F, cv::Scalar(0));
  EXPECT_EQ(vsd(none, none, test, k, 0.015, taus)[0], 1.0);
}

TEST(AreaUnderCurve, ByHand) {
  EXPECT_NEAR(areaUnderCurve({0.0, 0.05, 0.2}, 0.1), (1.0 + 0.5 + 0.0) / 3.0, 1e-15);
  EXPECT_EQ(areaUnderCurve({}, 0.1), 0.0);
}

TEST(RocAuc, ByHand) {
  EXPECT_EQ(rocAuc({0.9, 0.8}, {0.1, 0.2}), 1.0);  // separated
  EXPECT_EQ(rocAuc({0.1}, {0.9}), 0.0);            // reversed
  // 0.5 beats 0.4 and ties 0.5: (1 + 0.5) / 2 pairs; 0.3 beats nothing.
  EXPECT_EQ(rocAuc({0.5, 0.3}, {0.4, 0.5}), 1.5 / 4.0);
  EXPECT_TRUE(std::isnan(rocAuc({}, {0.5})));
  EXPECT_TRUE(std::isnan(rocAuc({0.5}, {})));
}

}  // namespace
}  // namespace poseservo::eval
