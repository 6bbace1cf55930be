// Sensor models: noise statistics against their parameters, dropouts, quantisation, determinism,
// gamma/exposure golden values, and image motion + blur against closed forms.
#include <algorithm>
#include <cmath>
#include <vector>

#include <opencv2/core.hpp>

#include "poseservo/render/sensor.hpp"

namespace poseservo {
namespace {

PinholeCamera<double> camera640() {
  CameraIntrinsics k;
  k.width = 640, k.height = 480, k.fx = 600, k.fy = 600, k.cx = 319.5, k.cy = 239.5;
  return PinholeCamera<double>(k);
}

TEST(DepthSensor, NoiseGrowsWithDistanceSquared) {
  const auto camera = camera640();
  DepthSensorConfig config;
  config.random_dropout = 0.0;
  config.quantization = 0.0;
  for (const double z : {0.5, 1.5, 3.0}) {
    cv::Mat depth(480, 640, CV_32F, cv::Scalar(z));
    applyDepthSensor(depth, {}, camera, config, 7);
    double sum = 0, sum2 = 0;
    int n = 0;
    for (int y = 1; y < 479; ++y)
      for (int x = 1; x < 639; ++x) {
        const double e = double(depth.at<float>(y, x)) - z;
        sum += e, sum2 += e * e, ++n;
      }
    const double mean = sum / n, stddev = std::sqrt(sum2 / n - mean * mean);
    const double expected = config.noise_base + config.noise_quadratic * z * z;
    EXPECT_NEAR(stddev, expected, 0.01 * expected) << "z = " << z;
    EXPECT_NEAR(mean, 0.0, 5.0 * expected / std::sqrt(n)) << "z = " << z;
  }
}

TEST(DepthSensor, DropoutsQuantisationAndRange) {
  const auto camera = camera640();
  DepthSensorConfig config;
  config.random_dropout = 0.05;
  config.discontinuity_dropout = 0.5;
  // Left half at 1 m, right half at 1.5 m: the two columns at the step are edges.
  cv::Mat depth(480, 640, CV_32F, cv::Scalar(1.0));
  depth.colRange(320, 640).setTo(1.5);
  depth.at<float>(10, 10) = 0.05f;  // closer than min_depth
  depth.at<float>(20, 20) = 7.0f;   // beyond max_depth
  cv::Mat noisy = depth.clone();
  applyDepthSensor(noisy, {}, camera, config, 3);
  EXPECT_EQ(noisy.at<float>(10, 10), 0.f);
  EXPECT_EQ(noisy.at<float>(20, 20), 0.f);
  int edge_dropped = 0, edge = 0, flat_dropped = 0, flat = 0;
  for (int y = 1; y < 479; ++y)
    for (int x = 100; x < 600; ++x) {
      const bool dropped = noisy.at<float>(y, x) == 0.f;
      if (x == 319 || x == 320)
        edge += 1, edge_dropped += dropped;
      else if (x > 300 && x < 340)
        flat += 1, flat_dropped += dropped;
      // Quantised to 0.1 mm.
      if (!dropped) {
        const double steps = double(noisy.at<float>(y, x)) / config.quantization;
        EXPECT_NEAR(steps, std::round(steps), 2e-3);
      }
    }
  // Edge pixels: dropped by the edge rule (0.5) or the random one (0.05): 1 - 0.5 * 0.95.
  EXPECT_NEAR(double(edge_dropped) / edge, 0.525, 0.06);
  EXPECT_NEAR(double(flat_dropped) / flat, 0.05, 0.015);
}

TEST(DepthSensor, GrazingSurfacesReadZero) {
  const auto camera = camera640();
  DepthSensorConfig config;
  config.random_dropout = 0.0;
  config.discontinuity_dropout = 0.0;
  cv::Mat depth(480, 640, CV_32F, cv::Scalar(1.0));
  // Normals that turn away from the central ray by 30 degrees (left half) and 85 degrees (right half).
  cv::Mat normals(480, 640, CV_32FC3);
  for (int y = 0; y < 480; ++y)
    for (int x = 0; x < 640; ++x) {
      const Eigen::Vector3d ray = camera.unproject(Eigen::Vector2d(x, y), 1.0).normalized();
      const Eigen::Vector3d side = ray.cross(Eigen::Vector3d::UnitY()).normalized();
      const double angle = (x < 320 ? 30.0 : 85.0) * M_PI / 180.0;
      const Eigen::Vector3d n = -std::cos(angle) * ray + std::sin(angle) * side;
      normals.at<cv::Vec3f>(y, x) = cv::Vec3f(float(n.x()), float(n.y()), float(n.z()));
    }
  applyDepthSensor(depth, normals, camera, config, 1);
  EXPECT_EQ(cv::countNonZero(depth.colRange(0, 320)), 320 * 480);
  EXPECT_EQ(cv::countNonZero(depth.colRange(320, 640)), 0);
}

TEST(DepthSensor, SameSeedSameImage) {
  const auto camera = camera640();
  cv::Mat a(480, 640, CV_32F, cv::Scalar(1.2)), b = a.clone(), c = a.clone();
  applyDepthSensor(a, {}, camera, {}, 42);
  applyDepthSensor(b, {}, camera, {}, 42);
  applyDepthSensor(c, {}, camera, {}, 43);
  EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0.0);
  EXPECT_GT(cv::norm(a, c, cv::NORM_INF), 0.0);
  cv::Mat wrong(100, 100, CV_32F, cv::Scalar(1.0));
  EXPECT_THROW(applyDepthSensor(wrong, {}, camera, {}, 1), InvalidArgument);
}

TEST(ColorSensor, NoiseGammaAndExposure) {
  ColorSensorConfig config;
  config.noise_stddev = 4.0;
  cv::Mat grey(480, 640, CV_8UC3, cv::Scalar::all(128));
  applyColorSensor(grey, config, 5);
  cv::Scalar mean, stddev;
  cv::meanStdDev(grey.reshape(1), mean, stddev);
  // Rounding to integers adds 1/12 to the variance.
  EXPECT_NEAR(stddev[0], std::sqrt(16.0 + 1.0 / 12.0), 0.05);
  EXPECT_NEAR(mean[0], 128.0, 0.05);
  config.noise_stddev = 0.0;
  config.gamma = 2.2;
  config.exposure = 1.5;
  cv::Mat image(2, 2, CV_8UC3, cv::Scalar::all(64));
  applyColorSensor(image, config, 5);
  EXPECT_EQ(image.at<cv::Vec3b>(0, 0)[1], int(std::lround(255.0 * std::pow(1.5 * 64 / 255.0, 1 / 2.2))));
}

TEST(ColorSensor, WhiteBalanceAndExposureJitter) {
  ColorSensorConfig config;
  config.noise_stddev = 0.0;
  config.white_balance = {1.2, 1.0, 0.5};  // R, G, B
  cv::Mat image(2, 2, CV_8UC3, cv::Scalar::all(100));
  applyColorSensor(image, config, 5);
  const cv::Vec3b bgr = image.at<cv::Vec3b>(1, 1);
  EXPECT_EQ(int(bgr[0]), 50);
  EXPECT_EQ(int(bgr[1]), 100);
  EXPECT_EQ(int(bgr[2]), 120);
  // Jitter: one gain per frame drawn from the seed, within exposure (1 +- j).
  config.white_balance = {1, 1, 1};
  config.exposure_jitter = 0.3;
  std::vector<int> levels;
  for (std::uint64_t seed = 1; seed <= 20; ++seed) {
    cv::Mat frame(4, 4, CV_8UC3, cv::Scalar::all(100));
    applyColorSensor(frame, config, seed);
    const cv::Vec3b p = frame.at<cv::Vec3b>(0, 0);
    EXPECT_EQ(p[0], p[1]);
    EXPECT_EQ(frame.at<cv::Vec3b>(3, 3), p) << "one gain for the whole frame";
    EXPECT_GE(int(p[0]), 70);
    EXPECT_LE(int(p[0]), 130);
    levels.push_back(p[0]);
  }
  EXPECT_GT(*std::max_element(levels.begin(), levels.end()) - *std::min_element(levels.begin(), levels.end()),
            20);
  config.exposure_jitter = 1.0;
  EXPECT_THROW(applyColorSensor(image, config, 1), InvalidArgument);
}

TEST(MotionBlur, CameraTranslationGivesUniformMotionAndARamp) {
  const auto camera = camera640();
  const double z = 2.0, tx = 0.02;  // the camera moved +2 cm along x during the exposure
  cv::Mat depth(480, 640, CV_32F, cv::Scalar(z));
  // A point at p_C now was at p_C + (tx, 0, 0) in the open-shutter camera frame.
  const cv::Mat motion = imageMotion(depth, {}, camera, {SE3d::fromTranslation(Eigen::Vector3d(tx, 0, 0))});
  const cv::Vec2f m = motion.at<cv::Vec2f>(100, 200);
  EXPECT_NEAR(m[0], camera.fx() * tx / z, 1e-4);  // 6 px
  EXPECT_NEAR(m[1], 0.0, 1e-4);
  // A black-white step at x = 320 blurs into a 6-pixel ramp.
  cv::Mat step(480, 640, CV_8UC3, cv::Scalar::all(0));
  step.colRange(320, 640).setTo(cv::Scalar::all(240));
  const cv::Mat blurred = motionBlur(step, motion, 7);
  EXPECT_EQ(blurred.at<cv::Vec3b>(50, 310)[0], 0);
  EXPECT_EQ(blurred.at<cv::Vec3b>(50, 330)[0], 240);
  // Pixel 317 samples 317 + {0..6}: 4 of 7 samples are white.
  EXPECT_NEAR(blurred.at<cv::Vec3b>(50, 317)[0], 240.0 * 4 / 7, 1.0);
}

}  // namespace
}  // namespace poseservo
