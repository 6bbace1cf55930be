#pragma once
/// A recorded camera: plays one scene folder of a BOP dataset (rgb/, depth/, scene_camera.json,
/// scene_gt.json when there) as a CameraSource. BOP stores no time stamps: image i (in im_id order)
/// is stamped start_time + i / fps. Paced on the wall clock at `speed` × real time, or as fast as
/// the consumer takes frames (speed 0). Ground truth, when the scene has it, travels with the
/// frames (for error logs and replaying localizers).
#include <atomic>
#include <cstdint>
#include <string>
#include <vector>

#include "poseservo/dataset/bop.hpp"
#include "poseservo/runtime/camera_source.hpp"

namespace poseservo {

struct BopSceneCameraConfig {
  std::string dataset;  ///< BOP root (holds camera.json)
  std::string split = "test";
  int scene_id = 1;
  double fps = 30.0;        ///< Hz: the stamps' spacing
  double speed = 1.0;       ///< × real time; 0: as fast as asked
  double start_time = 0.0;  ///< s, stamp of the first image (on the robot's clock)
  bool depth = true;        ///< false: colour only
  bool loop = false;        ///< start again after the last image (stamps keep increasing)
};

class BopSceneCamera final : public CameraSource {
 public:
  /// Reads the scene's tables; throws InputError naming the file when one is missing or malformed.
  explicit BopSceneCamera(BopSceneCameraConfig config);
  CameraIntrinsics intrinsics() const override { return intrinsics_; }
  bool hasDepth() const override { return config_.depth; }
  bool next(CameraFrame& frame) override;
  void stop() override { stop_.store(true); }
  std::size_t imageCount() const { return images_.size(); }

 private:
  BopSceneCameraConfig config_;
  bop::ScenePaths paths_;
  bop::SceneCamera cameras_;
  bop::SceneGt gt_;
  CameraIntrinsics intrinsics_;
  std::vector<int> images_;  ///< im_ids in order
  std::size_t next_ = 0;
  std::int64_t start_ns_ = -1;
  std::atomic<bool> stop_{false};
};

}  // namespace poseservo
