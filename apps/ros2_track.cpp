// poseservo-ros2-track: a ROS 2 tracking node without ROS. Reads colour, depth and camera info
// from ROS 2 topics over Cyclone DDS, runs OLT (the mesh-only PPF localizer, time-delay corrector,
// main tracker) on the objects of a BOP models folder, and publishes each object's pose
// (geometry_msgs/PoseStamped on <prefix>/obj_XXXXXX/pose, stamped with the image's capture stamp in
// the camera's optical frame), its tracking quality and lost flag, and /tf.
//
//   poseservo-ros2-track --models DIR [--objects 1,5] [--domain 0] [--loopback] [--seconds 0]
//                        [--color-topic T] [--depth-topic T] [--info-topic T] [--threads 2]
#include <atomic>
#include <chrono>
#include <cstdio>
#include <iostream>
#include <thread>

#include "command_line.hpp"
#include "dataset_models.hpp"
#include "poseservo/perception/ppf_localizer.hpp"
#include "poseservo/ros2/pose_stream.hpp"

using namespace poseservo;

int main(int argc, char** argv) try {
  std::string models_root, cache_option;
  std::vector<int> objects;
  ros2::DdsParticipantConfig dds;
  ros2::DdsCameraConfig camera_config;
  ros2::DdsPosePublisherConfig pose_config;
  ros2::PoseStreamConfig stream;
  PpfLocalizerConfig ppf_config;
  ppf_config.threads = 2;
  bool no_depth = false, no_tf = false, quiet = false;
  apps::OptionTable options(
      "usage: poseservo-ros2-track --models DIR [options]\n"
      "Tracks the objects of a BOP models folder on ROS 2 camera topics and publishes their poses.");
  options.text("--models", models_root, "BOP dataset root with models/ and models/models_info.json", "DIR")
      .numbers("--objects", objects, "object ids to look for (all of models_info.json)")
      .number("--domain", dds.domain_id, "ROS_DOMAIN_ID (0)")
      .flag("--loopback", dds.loopback_only, "talk over 127.0.0.1 only (this machine's ROS 2 graph)")
      .text("--color-topic", camera_config.color_topic, "colour image topic (/camera/color/image_raw)")
      .text("--depth-topic", camera_config.depth_topic,
            "depth registered to colour (/camera/aligned_depth_to_color/image_raw)")
      .flag("--no-depth", no_depth, "colour only (the tracker runs on colour alone; PPF needs depth)")
      .text("--info-topic", camera_config.info_topic, "camera info topic (/camera/color/camera_info)")
      .flag("--rectified", camera_config.rectified, "the images are rectified: intrinsics from P")
      .number("--pair-tolerance", camera_config.pair_tolerance,
              "s between a colour and a depth stamp (0.005)")
      .number("--info-timeout", camera_config.info_timeout, "s to wait for the camera info (5)")
      .text("--prefix", pose_config.prefix, "pose topics' prefix (/poseservo/objects)")
      .text("--tf-topic", pose_config.tf_topic, "TF topic (/tf)")
      .flag("--no-tf", no_tf, "publish no TF")
      .number("--seconds", stream.duration, "s of camera time to run (0: until Ctrl-C)")
      .number("--threads", ppf_config.threads, "threads of the PPF localizer's vote (2)")
      .text("--cache", cache_option, "view-model cache folder", "DIR")
      .flag("--quiet", quiet, "no progress");
  if (!options.parse(argc, argv)) return 0;
  if (models_root.empty()) throw InvalidArgument("--models DIR is required (see --help)");
  if (no_depth) camera_config.depth_topic = "";
  if (no_tf) pose_config.tf_topic = "";
  installStopSignalHandler();  // Ctrl-C / SIGTERM: stop, summarise, exit 130 / 143

  apps::DatasetModels models(models_root, apps::viewModelCacheDir(cache_option), quiet);
  if (objects.empty()) objects = models.ids();
  for (int id : objects) models.get(id);  // loads (or builds) every view model before the camera opens
  ros2::DdsParticipant participant(dds);
  if (!quiet)
    std::printf("waiting for %s\n", ros2::ddsTopicName(camera_config.info_topic, "--info-topic").c_str());
  ros2::DdsCamera camera(participant, camera_config);
  const CameraIntrinsics k = camera.intrinsics();
  if (!camera.frameId().empty()) stream.frame_id = camera.frameId();
  if (!quiet)
    std::printf("camera %dx%d, fx %.1f fy %.1f, frame '%s'\n", k.width, k.height, k.fx, k.fy,
                stream.frame_id.c_str());
  PpfLocalizer ppf(PinholeCamerad(k), ppf_config);
  for (int id : objects) ppf.addObject(id, models.ppfModel(id), models.get(id).view_model);
  LocalizerRef<PpfLocalizer> localizer(ppf);
  ros2::DdsPosePublisher publisher(participant, pose_config);

  // Ctrl-C while no frame comes: next() waits on DDS, so a watcher ends it.
  std::atomic<bool> done{false};
  std::thread watcher([&] {
    while (!done.load()) {
      if (stopRequested()) camera.stop();
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
  });
  ros2::PoseStreamResult r;
  try {
    r = ros2::streamPoses(
        camera, localizer, [&](int id) { return models.get(id).view_model; },
        [](int id) {
          char name[16];
          std::snprintf(name, sizeof name, "obj_%06d", id);
          return std::string(name);
        },
        publisher, stream, [] { return stopRequested(); });
  } catch (...) {
    done.store(true);
    watcher.join();
    throw;
  }
  done.store(true);
  watcher.join();

  const ros2::DdsCameraStatus s = camera.status();
  std::vector<double> ms(r.process_ms.begin(), r.process_ms.end());
  std::printf("tracked %ld frames, published %ld poses; per frame median %.1f ms, p99 %.1f ms\n", r.frames,
              r.published, quantile(ms, 0.5), quantile(ms, 0.99));
  std::printf(
      "camera: %llu frames, %llu malformed, %llu colour and %llu depth images without a partner, %llu "
      "camera info changes%s%s\n",
      static_cast<unsigned long long>(s.frames), static_cast<unsigned long long>(s.malformed),
      static_cast<unsigned long long>(s.color_unpaired), static_cast<unsigned long long>(s.depth_unpaired),
      static_cast<unsigned long long>(s.info_changes),
      s.last_problem.empty() ? "" : "; last: ", s.last_problem.c_str());
  std::printf("OLT: %ld localizer calls (%ld empty, %ld failed), %ld corrections applied, %ld stale\n",
              r.olt.localizer_calls, r.olt.localizer_empty, r.olt.localizer_failures,
              r.olt.corrections_applied, r.olt.corrections_stale);
  return apps::exitStatus();
} catch (const std::exception& e) {
  std::cerr << "poseservo-ros2-track: " << e.what() << "\n";
  return 1;
}
