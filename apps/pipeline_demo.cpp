// The threads and buffers of poseservo on today's parts, until panda_servo exists:
//   camera thread (30 Hz)  --SpscRingBuffer<Frame>-->  perception thread
//   perception thread      --LatestValue<Stamped<SE3d>>-->  control thread (1 kHz)
// The camera sees 8 marked points of an object moving on a known trajectory; perception
// estimates X_CO from the pixels by Gauss-Newton on SE(3); the control loop reads the newest
// pose each millisecond without ever waiting. Prints accuracy, pose age and drop counts.
//
// Usage: poseservo_pipeline_demo [seconds=2] [config.yaml with camera intrinsics]
#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "poseservo/core/camera.hpp"
#include "poseservo/core/clock.hpp"
#include "poseservo/core/config.hpp"
#include "poseservo/core/latest_value.hpp"
#include "poseservo/core/log.hpp"
#include "poseservo/core/ring_buffer.hpp"
#include "poseservo/core/se3.hpp"

namespace {

using namespace poseservo;
using Vector2 = Eigen::Vector2d;
using Vector3 = Eigen::Vector3d;
using Vector6 = Eigen::Matrix<double, 6, 1>;

struct DemoConfig {
  CameraIntrinsics camera{};
  double camera_rate_hz = 30.0;
  double control_rate_hz = 1000.0;
  double pixel_noise = 0.5;  // standard deviation, px
};
void readConfig(ConfigMap& map, DemoConfig& c) {
  map.field("camera", c.camera)
      .field("camera_rate_hz", c.camera_rate_hz)
      .field("control_rate_hz", c.control_rate_hz)
      .field("pixel_noise", c.pixel_noise);
}

struct Frame {
  Timestamp stamp;
  std::vector<Vector2> pixels;
  SE3d X_CO_true;  // kept only to score the estimate
};

/// Object trajectory in the camera frame: a slow circle with a wobble, 0.6 m in front.
SE3d objectPose(double t) {
  const Vector3 p(0.08 * std::cos(0.8 * t), 0.05 * std::sin(1.1 * t), 0.6 + 0.05 * std::sin(0.5 * t));
  return SE3d(SO3d::fromRpy(0.3 * std::sin(0.7 * t), 0.2 * std::cos(0.4 * t), 0.5 * t), p);
}

std::vector<Vector3> objectPoints() {
  std::vector<Vector3> points;
  for (int i = 0; i < 8; ++i)
    points.emplace_back((i & 1) ? 0.04 : -0.04, (i & 2) ? 0.03 : -0.03, (i & 4) ? 0.05 : -0.05);
  return points;
}

/// Gauss-Newton on X_CO <- X_CO exp(theta), residual = projection - observation.
SE3d estimatePose(const PinholeCamerad& camera, const std::vector<Vector3>& points_O,
                  const std::vector<Vector2>& pixels, SE3d X_CO) {
  for (int iteration = 0; iteration < 10; ++iteration) {
    Eigen::Matrix<double, 6, 6> H = Eigen::Matrix<double, 6, 6>::Zero();
    Vector6 g = Vector6::Zero();
    for (std::size_t i = 0; i < points_O.size(); ++i) {
      const Vector3 p_C = X_CO * points_O[i];
      if (p_C.z() <= 0.01) continue;
      Eigen::Matrix<double, 2, 3> J_proj;
      const Vector2 r = camera.project(p_C, &J_proj) - pixels[i];
      Eigen::Matrix<double, 3, 6> J_point;  // d(X exp(theta) p)/d theta = R [I, -p^]
      J_point << X_CO.rotationMatrix(), -X_CO.rotationMatrix() * SO3d::hat(points_O[i]);
      const Eigen::Matrix<double, 2, 6> J = J_proj * J_point;
      H += J.transpose() * J;
      g += J.transpose() * r;
    }
    const Vector6 step = -H.ldlt().solve(g);
    X_CO = X_CO * SE3d::exp(step);
    if (step.norm() < 1e-10) break;
  }
  return X_CO;
}

int run(double seconds, const DemoConfig& config) {
  const PinholeCamerad camera(config.camera);
  const std::vector<Vector3> points_O = objectPoints();
  RealClock clock;
  const Timestamp start = clock.now();
  const Timestamp end = start + fromSeconds(seconds);

  SpscRingBuffer<Frame> frames(4, OverflowPolicy::overwrite_oldest);
  LatestValue<Stamped<SE3d>> latest_pose;
  std::atomic<bool> stop{false};
  std::atomic<int> frames_made{0}, frames_solved{0};
  std::vector<double> translation_errors_mm, rotation_errors_deg;

  std::thread camera_thread([&] {
    std::mt19937 rng(7);
    std::normal_distribution<double> noise(0.0, config.pixel_noise);
    const Duration period = fromSeconds(1.0 / config.camera_rate_hz);
    for (Timestamp next = start; next < end && !stop; next = next + period) {
      clock.sleepUntil(next);
      Frame frame{clock.now(), {}, objectPose(toSeconds(clock.now() - start))};
      for (const auto& p_O : points_O)
        frame.pixels.push_back(camera.project(frame.X_CO_true * p_O) + Vector2(noise(rng), noise(rng)));
      frames.push(std::move(frame));
      ++frames_made;
    }
    stop = true;
  });

  std::thread perception_thread([&] {
    SE3d X_CO = objectPose(0.0) * SE3d::exp(Vector6::Constant(0.02));  // rough initial guess
    Frame frame;
    while (!stop || !frames.emptyApprox()) {
      if (!frames.popLatest(frame)) {
        std::this_thread::sleep_for(std::chrono::microseconds(200));
        continue;
      }
      X_CO = estimatePose(camera, points_O, frame.pixels, X_CO);
      latest_pose.write({frame.stamp, X_CO});
      const SE3d error = frame.X_CO_true.inverse() * X_CO;
      translation_errors_mm.push_back(error.translation().norm() * 1e3);
      rotation_errors_deg.push_back(error.rotation().log().norm() * 180.0 / 3.14159265358979);
      ++frames_solved;
    }
  });

  // The real-time loop: never waits on the others, only reads the newest pose.
  const Duration control_period = fromSeconds(1.0 / config.control_rate_hz);
  int ticks = 0, ticks_with_pose = 0;
  double max_age_ms = 0, sum_age_ms = 0;
  for (Timestamp next = start; next < end; next = next + control_period) {
    clock.sleepUntil(next);
    ++ticks;
    const Stamped<SE3d>& pose = latest_pose.latest();
    if (!latest_pose.hasValue()) continue;
    ++ticks_with_pose;
    const double age_ms = toSeconds(clock.now() - pose.stamp) * 1e3;
    max_age_ms = std::max(max_age_ms, age_ms);
    sum_age_ms += age_ms;
  }
  stop = true;
  camera_thread.join();
  perception_thread.join();

  auto median = [](std::vector<double> v) {
    if (v.empty()) return std::nan("");
    std::nth_element(v.begin(), v.begin() + long(v.size() / 2), v.end());
    return v[v.size() / 2];
  };
  std::printf("poseservo pipeline demo: %.1f s, camera %.0f Hz, control %.0f Hz\n", seconds,
              config.camera_rate_hz, config.control_rate_hz);
  std::printf("  frames: %d captured, %d solved, %zu dropped by the ring buffer\n", frames_made.load(),
              frames_solved.load(), frames.droppedCount());
  std::printf("  pose error: median %.3f mm, %.3f deg (pixel noise %.2f px)\n", median(translation_errors_mm),
              median(rotation_errors_deg), config.pixel_noise);
  std::printf("  control loop: %d ticks, %d with a pose; pose age mean %.2f ms, max %.2f ms\n", ticks,
              ticks_with_pose, ticks_with_pose ? sum_age_ms / ticks_with_pose : 0.0, max_age_ms);
  const bool ok = frames_solved.load() > 0 && median(translation_errors_mm) < 5.0;
  std::printf("  %s\n", ok ? "OK" : "FAILED: no accurate pose reached the control loop");
  return ok ? 0 : 1;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    const double seconds = argc > 1 ? std::atof(argv[1]) : 2.0;
    if (!(seconds > 0)) throw InvalidArgument("duration must be a positive number of seconds");
    const DemoConfig config = argc > 2 ? loadConfig<DemoConfig>(argv[2]) : DemoConfig{};
    return run(seconds, config);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "poseservo_pipeline_demo: %s\n", e.what());
    return 2;
  }
}
