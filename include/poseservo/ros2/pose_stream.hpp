#pragma once
/// The loop of a tracking node: OLT (localizer, time-delay corrector, main tracker) on a camera's
/// frames, every tracked object's pose published as ROS 2 messages the moment the frame is
/// tracked. The camera is any CameraSource (a DdsCamera for ROS 2 images, a BopSceneCamera for a
/// recording); the localizer any run-time Localizer (PpfLocalizer behind LocalizerRef, say).
///
/// Threads: the caller's thread reads frames, runs the main tracker and publishes; OLT's worker
/// runs the localizer and the corrector. Frames that arrive while the main tracker is busy wait in
/// the camera's queue (a DdsCamera keeps the newest `queue`).
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "poseservo/perception/olt.hpp"
#include "poseservo/ros2/dds.hpp"
#include "poseservo/runtime/camera_source.hpp"

namespace poseservo::ros2 {

struct PoseStreamConfig {
  OltConfig olt;
  double duration =
      0.0;  ///< s of camera time (stamps) after the first frame; 0: until the stream ends or stop
  std::string frame_id = "camera_color_optical_frame";  ///< the poses' header.frame_id
  /// s added to a frame's time to get its ROS stamp (the inverse of DdsCameraConfig.time_offset).
  double stamp_offset = 0.0;
};

struct PoseStreamResult {
  long frames = 0;     ///< tracked
  long published = 0;  ///< poses published (one per active track per frame)
  OltStats olt;
  /// ms per frame from the frame's arrival (next() returned) to its poses' publication.
  std::vector<float> process_ms;
  bool stopped = false;  ///< ended by `stop`
};

/// Runs until the stream ends, `duration` is reached or `stop()` returns true (polled every
/// frame; call camera.stop() from another thread to end a waiting next()). `name(obj_id)` names
/// each object's topics (a ROS 2 name token). Throws what the tracker or publisher throw.
PoseStreamResult streamPoses(CameraSource& camera, Localizer& localizer, ViewModelLookup models,
                             std::function<std::string(int obj_id)> name, DdsPosePublisher& publisher,
                             const PoseStreamConfig& config, std::function<bool()> stop = {});

}  // namespace poseservo::ros2
