#include "poseservo/runtime/recorded_camera.hpp"

#include <chrono>
#include <cmath>
#include <filesystem>
#include <thread>

#include <opencv2/imgcodecs.hpp>

#include "poseservo/core/error.hpp"
#include "poseservo/core/stoppable_sleep.hpp"

namespace poseservo {

BopSceneCamera::BopSceneCamera(BopSceneCameraConfig config)
    : config_(std::move(config)), paths_(bop::scenePaths(config_.dataset, config_.split, config_.scene_id)) {
  require(config_.fps > 0 && config_.fps <= 10000, "BopSceneCameraConfig.fps must be in (0, 10000], got ",
          config_.fps);
  require(config_.speed >= 0 && std::isfinite(config_.speed), "BopSceneCameraConfig.speed must be >= 0, got ",
          config_.speed);
  intrinsics_ =
      bop::readCameraInfo((std::filesystem::path(config_.dataset) / "camera.json").string()).intrinsics;
  cameras_ = bop::readSceneCamera(paths_.sceneCamera());
  if (std::filesystem::exists(paths_.sceneGt())) gt_ = bop::readSceneGt(paths_.sceneGt());
  for (const auto& [im_id, entry] : cameras_) images_.push_back(im_id);
  if (images_.empty()) throw InputError({paths_.sceneCamera(), -1, {}}, "the scene has no images");
}

bool BopSceneCamera::next(CameraFrame& frame) {
  if (stop_.load()) return false;
  if (next_ >= images_.size()) {
    if (!config_.loop) return false;
  }
  const std::size_t i = next_++;
  const int im_id = images_[i % images_.size()];
  const double stamp = config_.start_time + double(i) / config_.fps;
  if (config_.speed > 0) {
    if (start_ns_ < 0) start_ns_ = steadyNanoseconds();
    const std::int64_t due = start_ns_ + std::int64_t(1e9 * double(i) / (config_.fps * config_.speed));
    if (!sleepUntilOrStopped(due, stop_)) return false;
  }
  auto rgbd = std::make_shared<RgbdFrame>();
  rgbd->time = stamp;
  bop::readFrameImages(paths_, cameras_, im_id, {intrinsics_.width, intrinsics_.height}, rgbd->color,
                       config_.depth ? &rgbd->depth : nullptr);
  frame.rgbd = std::move(rgbd);
  frame.ground_truth.clear();
  if (const auto it = gt_.find(im_id); it != gt_.end())
    for (const bop::GtEntry& g : it->second) frame.ground_truth.push_back({g.obj_id, g.X_CO(), 1.0});
  return true;
}

}  // namespace poseservo
