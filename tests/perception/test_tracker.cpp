// Region + depth tracker: the linearised residuals against finite differences on SE(3),
// convergence from offsets on rendered frames (RGB-D, RGB-only, depth-only), a tracked rendered
// sequence, the quality score on right and wrong poses, two trackers on two threads, bad input;
// the depth search against a full scan of its window.
#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <thread>

#include "poseservo/core/error.hpp"
#include "poseservo/geometry/primitives.hpp"
#include "poseservo/perception/tracker.hpp"
#include "poseservo/render/renderer.hpp"
#include "support/box_scene.hpp"

namespace poseservo {
namespace {

using test::boxModel;
using test::BoxScene;
using test::rotationErrorDeg;
using test::translationError;

using Vector6 = Eigen::Matrix<double, 6, 1>;

SE3d randomPose(std::mt19937& rng, double angle, double distance) {
  std::normal_distribution<double> n(0.0, 1.0);
  const Eigen::Vector3d w = Eigen::Vector3d(n(rng), n(rng), n(rng)).normalized() * angle;
  const Eigen::Vector3d v = Eigen::Vector3d(n(rng), n(rng), n(rng)).normalized() * distance;
  return SE3d(SO3d::exp(w), v);
}

TEST(TrackerResiduals, ContourDisplacementMatchesFiniteDifferences) {
  const PinholeCamerad camera(CameraIntrinsics{});
  std::mt19937 rng(3);
  for (int trial = 0; trial < 20; ++trial) {
    const SE3d X_CO = SE3d::fromTranslation({0.02, -0.03, 0.6}) * randomPose(rng, 1.0, 0.0);
    const Eigen::Vector3d p_O = randomPose(rng, 0.0, 0.08).translation();
    const Eigen::Vector2d center(300, 250), normal = Eigen::Vector2d(0.6, -0.8);
    Vector6 J;
    tracker_detail::contourDisplacement(camera, X_CO, p_O, center, normal, &J);
    for (int i = 0; i < 6; ++i) {
      Vector6 h = Vector6::Zero();
      h[i] = 1e-6;
      const double plus =
          tracker_detail::contourDisplacement(camera, X_CO * SE3d::exp(h), p_O, center, normal, nullptr);
      const double minus =
          tracker_detail::contourDisplacement(camera, X_CO * SE3d::exp(-h), p_O, center, normal, nullptr);
      EXPECT_NEAR(J[i], (plus - minus) / 2e-6, 1e-4 * (1.0 + std::abs(J[i]))) << "component " << i;
    }
  }
}

TEST(TrackerResiduals, PointToPlaneMatchesFiniteDifferences) {
  std::mt19937 rng(4);
  for (int trial = 0; trial < 20; ++trial) {
    const SE3d X_CO = SE3d::fromTranslation({0.1, 0.0, 0.7}) * randomPose(rng, 2.0, 0.0);
    const Eigen::Vector3d p_O = randomPose(rng, 0.0, 0.05).translation();
    const Eigen::Vector3d n_O = randomPose(rng, 0.0, 1.0).translation();
    const Eigen::Vector3d q_C = X_CO * p_O + randomPose(rng, 0.0, 0.01).translation();
    Vector6 J;
    tracker_detail::pointToPlaneResidual(X_CO, p_O, n_O, q_C, &J);
    for (int i = 0; i < 6; ++i) {
      Vector6 h = Vector6::Zero();
      h[i] = 1e-6;
      const double plus = tracker_detail::pointToPlaneResidual(X_CO * SE3d::exp(h), p_O, n_O, q_C, nullptr);
      const double minus = tracker_detail::pointToPlaneResidual(X_CO * SE3d::exp(-h), p_O, n_O, q_C, nullptr);
      EXPECT_NEAR(J[i], (plus - minus) / 2e-6, 1e-7) << "component " << i;
    }
  }
}

struct ConvergenceCase {
  const char* mode;
  bool region, depth;
};

// The full scan nearestDepthPixel must agree with: every pixel of the grid in row-major order,
// strictly nearer than the best so far and than the radius.
std::pair<int, int> nearestByFullScan(const cv::Mat& depth, const std::vector<float>& ray_x,
                                      const std::vector<float>& ray_y, int u0, int v0,
                                      const std::vector<int>& offsets, const Eigen::Vector3f& p,
                                      double radius) {
  float best = float(radius * radius);
  std::pair<int, int> found{-1, -1};
  for (const int dv : offsets) {
    const int v = v0 + dv;
    if (v < 0 || v >= depth.rows) continue;
    for (const int du : offsets) {
      const int u = u0 + du;
      if (u < 0 || u >= depth.cols) continue;
      const float d = depth.at<float>(v, u);
      if (!(d > 0.f && d < 1e6f)) continue;
      const float ex = ray_x[std::size_t(u)] * d - p.x(), ey = ray_y[std::size_t(v)] * d - p.y(),
                  ez = d - p.z();
      const float dist2 = ex * ex + ey * ey + ez * ez;
      if (dist2 < best) best = dist2, found = {u, v};
    }
  }
  return found;
}

TEST(TrackerDepthSearch, NearestDepthPixelFindsWhatTheFullScanFinds) {
  // A tilted plane with noise, holes (0 and NaN) and a step, on a 64 x 48 image; windows of every
  // size, stride and position (partly outside the image), points near and far from the surface.
  const int cols = 64, rows = 48;
  const float f = 50.f;
  std::vector<float> ray_x(cols), ray_y(rows);
  for (int u = 0; u < cols; ++u) ray_x[std::size_t(u)] = (float(u) - 31.5f) / f;
  for (int v = 0; v < rows; ++v) ray_y[std::size_t(v)] = (float(v) - 23.5f) / f;
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> unit(0.f, 1.f);
  std::normal_distribution<float> noise(0.f, 0.002f);
  cv::Mat depth(rows, cols, CV_32FC1);
  for (int v = 0; v < rows; ++v)
    for (int u = 0; u < cols; ++u) {
      float d = 0.8f + 0.004f * float(u) - 0.002f * float(v) + noise(rng) + (u > 40 ? 0.05f : 0.f);
      const float hole = unit(rng);
      if (hole < 0.05f)
        d = 0.f;
      else if (hole < 0.08f)
        d = std::numeric_limits<float>::quiet_NaN();
      depth.at<float>(v, u) = d;
    }
  int found = 0;
  for (int trial = 0; trial < 4000; ++trial) {
    const int steps = int(unit(rng) * 8.f), stride = 1 + int(unit(rng) * 4.f);
    std::vector<int> offsets;
    for (int i = -steps; i <= steps; ++i) offsets.push_back(i * stride);
    const int u0 = int(unit(rng) * 80.f) - 8, v0 = int(unit(rng) * 64.f) - 8;
    // Near the plane below the window's centre (up to 3 cm off), or anywhere in 0.7-1.1 m.
    const float plane =
        0.8f + 0.004f * float(std::clamp(u0, 0, cols - 1)) - 0.002f * float(std::clamp(v0, 0, rows - 1));
    const float z = trial % 4 == 0 ? 0.7f + 0.4f * unit(rng) : plane + 0.06f * (unit(rng) - 0.5f);
    const Eigen::Vector3f p((float(u0) - 31.5f + 3.f * (unit(rng) - 0.5f)) / f * z,
                            (float(v0) - 23.5f + 3.f * (unit(rng) - 0.5f)) / f * z, z);
    const double radius = 0.005 + 0.1 * double(unit(rng));
    const auto expected = nearestByFullScan(depth, ray_x, ray_y, u0, v0, offsets, p, radius);
    const auto got = tracker_detail::nearestDepthPixel(depth, ray_x.data(), ray_y.data(), u0, v0,
                                                       offsets.data(), int(offsets.size()), p, radius);
    ASSERT_EQ(got, expected) << "trial " << trial << ": window " << offsets.size() << " at (" << u0 << ", "
                             << v0 << "), stride " << stride << ", radius " << radius;
    found += got.first >= 0;
  }
  EXPECT_GT(found, 1000);  // ~40 % of the trials have a nearest pixel: the comparison is not vacuous
}

TEST(TrackerDepthSearch, EqualDistancesGoToTheFirstPixelInRowMajorOrder) {
  // Rays at multiples of 1/64 on a flat depth of 1: a point half-way between four pixel rays is
  // exactly as far from all four; the full scan picks the top-left one.
  const int n = 9;
  std::vector<float> ray(n);
  for (int k = 0; k < n; ++k) ray[std::size_t(k)] = float(k - 4) / 64.f;
  const cv::Mat depth(n, n, CV_32FC1, cv::Scalar(1.0));
  const std::vector<int> offsets{-4, -3, -2, -1, 0, 1, 2, 3, 4};
  const Eigen::Vector3f p(0.5f / 64.f, 0.5f / 64.f, 1.f);
  const auto got =
      tracker_detail::nearestDepthPixel(depth, ray.data(), ray.data(), 4, 4, offsets.data(), 9, p, 0.1);
  EXPECT_EQ(got, std::make_pair(4, 4));
  EXPECT_EQ(got, nearestByFullScan(depth, ray, ray, 4, 4, offsets, p, 0.1));
  // Nothing within the radius.
  EXPECT_EQ(tracker_detail::nearestDepthPixel(depth, ray.data(), ray.data(), 4, 4, offsets.data(), 9,
                                              Eigen::Vector3f(0.f, 0.f, 1.5f), 0.1),
            std::make_pair(-1, -1));
  // A window larger than kMaxWindowSamples is refused before anything is read.
  const std::vector<int> too_many(tracker_detail::kMaxWindowSamples + 1, 0);
  EXPECT_THROW(tracker_detail::nearestDepthPixel(depth, ray.data(), ray.data(), 4, 4, too_many.data(),
                                                 int(too_many.size()), p, 0.1),
               InvalidArgument);
}

class TrackerConvergence : public ::testing::TestWithParam<ConvergenceCase> {};

TEST_P(TrackerConvergence, FromTenDegreesAndTwoCentimetres) {
  BoxScene s;
  const auto model = boxModel(*s.mesh);
  TrackerConfig config;
  config.region.enabled = GetParam().region;
  config.depth.enabled = GetParam().depth;
  SE3d X_CO_gt;
  const RgbdFrame frame = s.render(BoxScene::cameraPose(0.4, 0.5), &X_CO_gt);
  std::mt19937 rng(7);
  int converged = 0;
  const int trials = 6;
  for (int trial = 0; trial < trials; ++trial) {
    Tracker tracker(s.camera, config);
    const int id = tracker.addObject("box", model);
    tracker.initialize(id, X_CO_gt, frame);  // histograms from the true pose
    tracker.setPose(id, X_CO_gt * randomPose(rng, 10.0 * M_PI / 180.0, 0.02));
    TrackedPose result;
    for (int k = 0; k < 4; ++k) result = tracker.track(frame)[std::size_t(id)];
    ASSERT_TRUE(result.X_CO.allFinite());
    const bool ok =
        rotationErrorDeg(result.X_CO, X_CO_gt) < 2.0 && translationError(result.X_CO, X_CO_gt) < 0.005;
    converged += ok;
    if (ok) {
      EXPECT_FALSE(result.lost) << GetParam().mode;
      EXPECT_GT(result.quality, 0.6) << GetParam().mode;
    }
  }
  EXPECT_GE(converged, trials - 1) << GetParam().mode;
}

INSTANTIATE_TEST_SUITE_P(Modes, TrackerConvergence,
                         ::testing::Values(ConvergenceCase{"rgbd", true, true},
                                           ConvergenceCase{"rgb", true, false},
                                           ConvergenceCase{"depth", false, true}),
                         [](const auto& test) { return std::string(test.param.mode); });

TEST(Tracker, FollowsARenderedOrbitAndScoresWrongPosesLow) {
  BoxScene s;
  const auto model = boxModel(*s.mesh);
  Tracker tracker(s.camera);
  const int id = tracker.addObject("box", model);
  SE3d X_CO_gt;
  RgbdFrame frame = s.render(BoxScene::cameraPose(0.0, 0.5), &X_CO_gt);
  tracker.initialize(id, X_CO_gt, frame);
  double worst_t = 0, worst_r = 0, min_quality = 1;
  for (int k = 1; k <= 30; ++k) {  // 1 degree and ~2 mm of camera motion per frame
    frame = s.render(BoxScene::cameraPose(k * M_PI / 180.0, 0.5 + 0.003 * k), &X_CO_gt);
    const TrackedPose& result = tracker.track(frame)[std::size_t(id)];
    worst_t = std::max(worst_t, translationError(result.X_CO, X_CO_gt));
    worst_r = std::max(worst_r, rotationErrorDeg(result.X_CO, X_CO_gt));
    min_quality = std::min(min_quality, result.quality);
    EXPECT_FALSE(result.lost) << "frame " << k;
  }
  EXPECT_LT(worst_t, 0.004);
  EXPECT_LT(worst_r, 1.5);
  EXPECT_GT(min_quality, 0.7);
  // A pose 12 cm beside the object: the tracker cannot reach it and must say so.
  tracker.setPose(id, SE3d::fromTranslation({0.12, 0.0, 0.0}) * X_CO_gt);
  const TrackedPose& wrong = tracker.track(frame)[std::size_t(id)];
  EXPECT_TRUE(wrong.lost);
  EXPECT_LT(wrong.quality, 0.35);
  EXPECT_TRUE(wrong.X_CO.allFinite());
}

TEST(Tracker, TwoInstancesOnTwoThreadsMatchOneThread) {
  BoxScene s;
  const auto model = boxModel(*s.mesh);
  SE3d X_CO_gt;
  const RgbdFrame frame = s.render(BoxScene::cameraPose(1.0, 0.6), &X_CO_gt);
  const SE3d start = X_CO_gt * SE3d::exp((Vector6() << 0.01, -0.01, 0.005, 0.05, 0.02, -0.03).finished());
  auto run = [&](SE3d& out) {
    Tracker tracker(s.camera);
    const int id = tracker.addObject("box", model);
    tracker.initialize(id, X_CO_gt, frame);
    tracker.setPose(id, start);
    for (int k = 0; k < 20; ++k) out = tracker.track(frame)[0].X_CO;
  };
  SE3d sequential, a, b;
  run(sequential);
  std::thread ta([&] { run(a); }), tb([&] { run(b); });
  ta.join(), tb.join();
  EXPECT_EQ(a.matrix(), sequential.matrix());
  EXPECT_EQ(b.matrix(), sequential.matrix());
}

TEST(Tracker, TwoInstancesOfOneModelConvergeEachToItsOwn) {
  BoxScene s;
  const int second = s.scene.addInstance(0, SE3d(SO3d::exp(Eigen::Vector3d(0, 0, 0.6)), {0.0, 0.25, 0.11}));
  s.scene.commit();
  const auto model = boxModel(*s.mesh);
  const SE3d X_WC = BoxScene::cameraPose(0.2, 0.6) * SE3d::fromTranslation({0.12, 0.0, -0.1});
  const RgbdFrame frame = s.render(X_WC, nullptr);
  const SE3d truth[2] = {X_WC.inverse() * s.scene.pose(s.box), X_WC.inverse() * s.scene.pose(second)};
  Tracker tracker(s.camera);
  for (int k = 0; k < 2; ++k) {
    const int id = tracker.addObject("box", model);  // the same shared model twice
    tracker.initialize(id, truth[k], frame);
    tracker.setPose(id,
                    truth[k] * SE3d::exp((Vector6() << 0.015, -0.01, 0.01, 0.06, -0.04, 0.05).finished()));
  }
  for (int k = 0; k < 4; ++k) tracker.track(frame);
  for (int k = 0; k < 2; ++k) {
    const TrackedPose& result = tracker.poses()[std::size_t(k)];
    EXPECT_LT(translationError(result.X_CO, truth[k]), 0.003) << "instance " << k;
    EXPECT_LT(rotationErrorDeg(result.X_CO, truth[k]), 1.5) << "instance " << k;
    EXPECT_FALSE(result.lost) << "instance " << k;
  }
}

TEST(Tracker, BadInputIsAnErrorOrLostNeverANan) {
  BoxScene s;
  const auto model = boxModel(*s.mesh);
  Tracker tracker(s.camera);
  const int id = tracker.addObject("box", model);
  SE3d X_CO_gt;
  const RgbdFrame frame = s.render(BoxScene::cameraPose(0.3, 0.5), &X_CO_gt);
  tracker.initialize(id, X_CO_gt, frame);

  RgbdFrame small{0.0, cv::Mat(240, 320, CV_8UC3, cv::Scalar::all(0)), cv::Mat()};
  EXPECT_THROW(tracker.track(small), InvalidArgument);
  RgbdFrame wrong_type{0.0, frame.color, cv::Mat(480, 640, CV_16UC1, cv::Scalar(0))};
  EXPECT_THROW(tracker.track(wrong_type), InvalidArgument);
  EXPECT_THROW(tracker.setPose(id, SE3d::fromTranslation({std::nan(""), 0, 0})), InvalidArgument);

  // NaN and zero depth: no depth correspondences, the colour still tracks.
  RgbdFrame nan_depth{0.0, frame.color, cv::Mat(480, 640, CV_32FC1, cv::Scalar(std::nan("")))};
  const TrackedPose a = tracker.track(nan_depth)[0];
  EXPECT_TRUE(a.X_CO.allFinite());
  EXPECT_LT(translationError(a.X_CO, X_CO_gt), 0.01);
  RgbdFrame zero_depth{0.0, frame.color, cv::Mat::zeros(480, 640, CV_32FC1)};
  EXPECT_TRUE(tracker.track(zero_depth)[0].X_CO.allFinite());
  // Depth-only tracking without a depth image is a usage error.
  TrackerConfig depth_only;
  depth_only.region.enabled = false;
  Tracker depth_tracker(s.camera, depth_only);
  depth_tracker.addObject("box", model);
  EXPECT_THROW(depth_tracker.track({0.0, frame.color, cv::Mat()}), InvalidArgument);

  // Out of view (behind the camera, and far to the side): lost, the pose stays finite.
  for (const SE3d& away : {SE3d::fromTranslation({0, 0, -1.0}), SE3d::fromTranslation({2.0, 0, 0.6})}) {
    tracker.setPose(id, away);
    const TrackedPose out = tracker.track(frame)[0];
    EXPECT_TRUE(out.lost);
    EXPECT_EQ(out.quality, 0.0);
    EXPECT_TRUE(out.X_CO.allFinite());
  }
  // A degenerate mesh never becomes a model.
  TriangleMesh flat;
  flat.vertices = Eigen::Matrix3Xf::Zero(3, 3);
  flat.faces = TriangleMesh::Faces::Zero(3, 1);
  EXPECT_THROW(ViewModel::build(flat), std::exception);
  EXPECT_THROW(tracker.addObject("none", nullptr), InvalidArgument);
}

}  // namespace
}  // namespace poseservo
