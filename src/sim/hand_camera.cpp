#include "poseservo/sim/hand_camera.hpp"

#include <algorithm>
#include <chrono>
#include <thread>

#include "poseservo/core/error.hpp"
#include "poseservo/core/stoppable_sleep.hpp"
#include "poseservo/robot/kinematics.hpp"

namespace poseservo {

RenderedHandCamera::RenderedHandCamera(ServoScene& scene, const robot::Modeld& model,
                                       const std::string& camera_frame, LatestValue<RobotState>& truth,
                                       HandCameraConfig config)
    : scene_(scene),
      model_(model),
      data_(model),
      frame_(model.frameId(camera_frame)),
      truth_(truth),
      config_(config) {
  require(config.rate > 0 && config.rate <= 1000, "HandCameraConfig.rate must be in (0, 1000] Hz, got ",
          config.rate);
  require(config.latency >= 0 && config.latency < 10, "HandCameraConfig.latency must be in [0, 10) s, got ",
          config.latency);
}

bool RenderedHandCamera::sleepUntil(double seconds_since_start) {
  return sleepUntilOrStopped(start_ns_ + std::int64_t(seconds_since_start * 1e9), stop_);
}

bool RenderedHandCamera::next(CameraFrame& frame) {
  if (!started_) start_ns_ = steadyNanoseconds(), started_ = true;
  if (!sleepUntil(double(index_) / config_.rate)) return false;
  const RobotState& s = truth_.latest();
  robot::forwardKinematics(model_, data_, s.q);
  const SE3d X_BC = robot::updateFramePlacement(model_, data_, frame_);
  const bool occluded = s.time >= config_.occlusion_from && s.time < config_.occlusion_to;
  const double phase =
      occluded ? (s.time - config_.occlusion_from) / (config_.occlusion_to - config_.occlusion_from) : 0;
  const auto t0 = std::chrono::steady_clock::now();
  scene_.render(s.time, X_BC, index_ + 1, occluded, phase, images_);
  render_seconds_.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  frame.rgbd =
      std::make_shared<const RgbdFrame>(RgbdFrame{s.time, images_.color.clone(), images_.depth.clone()});
  frame.ground_truth = {{1, X_BC.inverse() * scene_.objectPose(s.time), 1.0}};
  const double captured = double(steadyNanoseconds() - start_ns_) * 1e-9;
  ++index_;
  if (config_.latency > 0 && !sleepUntil(captured + config_.latency)) return false;
  return true;
}

}  // namespace poseservo
