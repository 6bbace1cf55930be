// poseservo-ros2-play: publishes one scene of a BOP dataset as a ROS 2 RGB-D camera does (colour
// bgr8, depth registered to colour, camera info, one stamp), over Cyclone DDS at the scene's frame
// rate, so that poseservo-ros2-track (or any ROS 2 node) can be tried without a camera.
//
//   poseservo-ros2-play --dataset DIR [--scene 1] [--fps 30] [--loop] [--domain 0] [--loopback]
//                       [--clock wall|scene] [--depth-encoding 32FC1|16UC1] [--wait 10]
#include <chrono>
#include <cstdio>
#include <iostream>
#include <thread>

#include "command_line.hpp"
#include "poseservo/core/quantile.hpp"
#include "poseservo/ros2/dds.hpp"
#include "poseservo/runtime/recorded_camera.hpp"

using namespace poseservo;

int main(int argc, char** argv) try {
  BopSceneCameraConfig scene;
  ros2::DdsParticipantConfig dds;
  ros2::DdsRgbdPublisherConfig topics;
  std::string clock = "wall";
  double wait = 10.0;
  long max_frames = 0;
  bool no_depth = false, quiet = false;
  apps::OptionTable options(
      "usage: poseservo-ros2-play --dataset DIR [options]\n"
      "Publishes a BOP scene as ROS 2 sensor_msgs/Image (colour, depth) and CameraInfo over DDS.");
  options.text("--dataset", scene.dataset, "BOP dataset root (holds camera.json)", "DIR")
      .text("--split", scene.split, "split folder (test)")
      .number("--scene", scene.scene_id, "scene id (1)")
      .number("--fps", scene.fps, "frame rate of the recording and of publication, Hz (30)")
      .number("--speed", scene.speed, "x real time (1); 0: as fast as DDS takes them")
      .flag("--loop", scene.loop, "start again after the last image")
      .number("--frames", max_frames, "stop after this many frames (0: the scene, or forever with --loop)")
      .number("--domain", dds.domain_id, "ROS_DOMAIN_ID (0)")
      .flag("--loopback", dds.loopback_only, "talk over 127.0.0.1 only (this machine's ROS 2 graph)")
      .text("--color-topic", topics.color_topic, "colour image topic (/camera/color/image_raw)")
      .text("--depth-topic", topics.depth_topic, "depth topic (/camera/aligned_depth_to_color/image_raw)")
      .flag("--no-depth", no_depth, "publish colour only")
      .text("--info-topic", topics.info_topic, "camera info topic (/camera/color/camera_info)")
      .text("--frame-id", topics.frame_id, "header.frame_id (camera_color_optical_frame)")
      .text("--depth-encoding", topics.depth_encoding, "32FC1 (metres, exact) or 16UC1 (millimetres)")
      .text("--clock", clock, "wall: stamps from the system clock, as a driver's; scene: i / fps from 0")
      .number("--wait", wait, "s to wait for a subscriber on the colour topic before playing (10; 0: none)")
      .flag("--quiet", quiet, "no progress");
  if (!options.parse(argc, argv)) return 0;
  if (scene.dataset.empty()) throw InvalidArgument("--dataset DIR is required (see --help)");
  if (clock != "wall" && clock != "scene")
    throw InvalidArgument("--clock must be wall or scene, got '" + clock + "'");
  if (!(wait >= 0)) throw InvalidArgument("--wait must be >= 0");
  if (no_depth) topics.depth_topic = "", scene.depth = false;
  installStopSignalHandler();

  BopSceneCamera camera(scene);
  ros2::DdsParticipant participant(dds);
  ros2::DdsRgbdPublisher publisher(participant, topics);
  const CameraIntrinsics intrinsics = camera.intrinsics();
  if (wait > 0) {
    if (!quiet)
      std::printf("waiting up to %.0f s for a subscriber on %s\n", wait, topics.color_topic.c_str());
    const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(wait);
    while (publisher.colorSubscribers() == 0 && std::chrono::steady_clock::now() < until && !stopRequested())
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  // Wall clock: the stamps are the system clock's at the first frame plus i / fps, as a driver's
  // would be, so ROS 2 tools (tf, message_filters, topic delay) see a live camera.
  const double start =
      clock == "wall"
          ? std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count()
          : 0.0;
  CameraFrame frame;
  long published = 0;
  std::vector<double> publish_ms;
  const auto t0 = std::chrono::steady_clock::now();
  while (!stopRequested() && (max_frames == 0 || published < max_frames) && camera.next(frame)) {
    RgbdFrame stamped = *frame.rgbd;
    stamped.time += start;
    const auto before = std::chrono::steady_clock::now();
    publisher.publish(stamped, intrinsics);
    publish_ms.push_back(
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - before).count());
    ++published;
    if (!quiet && published % 100 == 0)
      std::printf("%ld frames, %d subscriber(s)\n", published, publisher.colorSubscribers());
  }
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf("published %ld frames of %dx%d in %.1f s (%.1f Hz); publish call median %.2f ms, max %.2f ms\n",
              published, intrinsics.width, intrinsics.height, seconds,
              seconds > 0 ? double(published) / seconds : 0.0, quantile(publish_ms, 0.5),
              quantile(publish_ms, 1.0));
  return apps::exitStatus();
} catch (const std::exception& e) {
  std::cerr << "poseservo-ros2-play: " << e.what() << "\n";
  return 1;
}
