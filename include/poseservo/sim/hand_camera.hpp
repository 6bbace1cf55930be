#pragma once
/// The simulated eye-in-hand RGB-D camera behind the camera interface: at `rate` it reads the
/// arm's true state, renders the ServoScene from the camera frame there (sensor noise included)
/// and stamps the frame with that state's time; `latency` delays the delivery (not the stamp), as
/// a USB camera's transfer would. It knows the ground truth and passes it on (for the error logs
/// and the replayed localizer). With `ServoSceneConfig.renderer = "mujoco"` it is the MuJoCo
/// camera: the scene's images come from MuJoCo's renderer (sim/mujoco_camera.hpp), the sensor
/// models on top; building the scene throws with EGL's reason when no GL context can be made.
#include <atomic>
#include <cstdint>
#include <vector>

#include "poseservo/core/latest_value.hpp"
#include "poseservo/robot/model.hpp"
#include "poseservo/runtime/camera_source.hpp"
#include "poseservo/runtime/robot_interface.hpp"
#include "poseservo/sim/servo_scene.hpp"

namespace poseservo {

struct HandCameraConfig {
  double rate = 30.0;                             ///< Hz
  double latency = 0.0;                           ///< s from capture to delivery
  double occlusion_from = -1, occlusion_to = -1;  ///< s: a bar sweeps across the view
};

class RenderedHandCamera final : public CameraSource {
 public:
  /// `model`'s frame `camera_frame` is the camera; `truth` is the simulated robot's state slot
  /// (this camera is its only reader). All must outlive the camera.
  RenderedHandCamera(ServoScene& scene, const robot::Modeld& model, const std::string& camera_frame,
                     LatestValue<RobotState>& truth, HandCameraConfig config = {});
  CameraIntrinsics intrinsics() const override { return scene_.camera().intrinsics(); }
  bool hasDepth() const override { return true; }
  bool next(CameraFrame& frame) override;
  void stop() override { stop_.store(true); }
  /// Wall time of each render, s (read after the run).
  const std::vector<double>& renderSeconds() const { return render_seconds_; }

 private:
  bool sleepUntil(double seconds_since_start);
  ServoScene& scene_;
  const robot::Modeld& model_;
  robot::Datad data_;
  int frame_;
  LatestValue<RobotState>& truth_;
  HandCameraConfig config_;
  std::atomic<bool> stop_{false};
  bool started_ = false;
  std::int64_t start_ns_ = 0;
  std::uint64_t index_ = 0;
  RenderImages images_;
  std::vector<double> render_seconds_;
};

}  // namespace poseservo
