#include "poseservo/ros2/pose_stream.hpp"

#include <chrono>
#include <cmath>
#include <map>

#include "poseservo/core/error.hpp"

namespace poseservo::ros2 {

PoseStreamResult streamPoses(CameraSource& camera, Localizer& localizer, ViewModelLookup models,
                             std::function<std::string(int obj_id)> name, DdsPosePublisher& publisher,
                             const PoseStreamConfig& config, std::function<bool()> stop) {
  if (!(config.duration >= 0) || !std::isfinite(config.duration))
    throw InvalidArgument(detail::concat("PoseStreamConfig.duration: ", config.duration, " s must be >= 0"));
  if (!name) throw InvalidArgument("streamPoses: no object naming function");
  const PinholeCamerad pinhole(camera.intrinsics());
  OltScheduler<Localizer, Tracker> olt(
      localizer, [pinhole] { return Tracker(pinhole); }, std::move(models), config.olt);
  olt.start();
  PoseStreamResult result;
  std::map<int, std::string> names;  // obj_id -> topic name, asked once
  CameraFrame frame;
  double first_time = std::nan("");
  while (!(stop && stop()) && camera.next(frame)) {
    const auto arrived = std::chrono::steady_clock::now();
    const double t = frame.rgbd->time;
    if (std::isnan(first_time)) first_time = t;
    if (config.duration > 0 && t - first_time > config.duration) break;
    const OltOutput& out = olt.processFrame(frame.rgbd);
    const Stamp stamp = toStamp(t + config.stamp_offset);
    for (const OltPose& pose : out.poses) {
      auto it = names.find(pose.obj_id);
      if (it == names.end()) it = names.emplace(pose.obj_id, name(pose.obj_id)).first;
      publisher.publish(it->second, stamp, config.frame_id, pose.X_CO, pose.quality, pose.lost);
      ++result.published;
    }
    ++result.frames;
    result.process_ms.push_back(
        float(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - arrived).count()));
  }
  result.stopped = stop && stop();
  olt.stop();
  result.olt = olt.stats();
  return result;
}

}  // namespace poseservo::ros2
