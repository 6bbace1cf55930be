// panda_servo: a simulated Franka Panda with an eye-in-hand RGB-D camera keeps its view of a
// moving object. The loop is the library's ServoRuntime (runtime/servo_runtime.hpp) over the
// simulated robot and hand camera (sim/); this file is the command line and the reporting.
// --virtual runs the deterministic virtual-time loop instead (the step-response experiment).
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <thread>

#include <nlohmann/json.hpp>

#include "command_line.hpp"
#include "dataset_models.hpp"
#include "mjpeg_avi.hpp"
#include "plot.hpp"
#include "poseservo/geometry/primitives.hpp"
#include "poseservo/runtime/servo_log.hpp"
#include "poseservo/runtime/stop_signal.hpp"
#include "poseservo/sim/hand_camera.hpp"
#include "poseservo/sim/simulated_robot.hpp"

namespace fs = std::filesystem;
using namespace poseservo;

namespace {

struct Options {
  double seconds = 10, camera_rate = 30, mpc_rate = 100, wv = 100, latency = 0.25, step_deg = 30,
         mass_scale = 1.02, camera_latency = 0, wc = -1, integral_gain = -1;
  int mpc_iterations = 1;
  std::pair<double, double> outage{-1, -1}, occlusion{-1, -1};
  std::string object = "textured_box", motion = "drift", out = "panda_servo_results", cache,
              localizer = "replay";
  bool virtual_time = false, no_perception = false, no_frames = false, quiet = false, no_prediction = false;
};

apps::OptionTable optionTable(Options& o) {
  apps::OptionTable t(
      "usage: panda_servo [options]\n"
      "Real time (default): camera -> OLT (tracker + localizer) -> MPC -> 1 kHz Riccati feedback -> "
      "simulated\n"
      "Panda, on threads. --virtual: the deterministic virtual-time loop (same output every run).");
  t.number("--seconds", o.seconds, "run length, s (10; --virtual: 3)")
      .text("--object", o.object, "built-in object or mesh path (textured_box)")
      .text("--motion", o.motion, "drift | still | handheld | steps (drift)")
      .text("--out", o.out, "results folder (panda_servo_results)", "DIR")
      .number("--camera-rate", o.camera_rate, "Hz (30)")
      .number("--mpc-rate", o.mpc_rate, "Hz (100)")
      .number("--mpc-iterations", o.mpc_iterations, "FDDP iterations per MPC step (1)")
      .number("--wv", o.wv, "camera placement weight w_v (100)")
      .number("--wc", o.wc, "camera velocity weight w_c (library default)")
      .number("--integral-gain", o.integral_gain, "1/s, integral action on the camera pose; 0: off (library default)")
      .flag("--no-prediction", o.no_prediction, "servo on the newest estimate, no object-motion prediction")
      .number("--latency", o.latency, "s per replayed localization (0.25)")
      .number("--step", o.step_deg, "--virtual: step of the desired view, deg (30)")
      .number("--mass-scale", o.mass_scale, "plant link masses x this (1.02)")
      .number("--camera-latency", o.camera_latency, "s from capture to delivery (0)")
      .range("--localizer-outage", o.outage, "s: the localizer finds nothing on frames captured then")
      .range("--occlusion", o.occlusion, "s: a bar sweeps between camera and object")
      .text("--localizer", o.localizer, "replay (recorded CosyPose errors) | ppf (mesh-only, on the frames)")
      .text("--cache", o.cache, "view-model cache folder (~/.cache/poseservo/view_models)", "DIR")
      .flag("--virtual", o.virtual_time, "deterministic virtual time")
      .flag("--no-perception", o.no_perception, "servo on the known object pose")
      .flag("--no-frames", o.no_frames, "no camera.avi")
      .flag("--quiet", o.quiet, "no progress bar");
  return t;
}

/// The controller and target options shared by both modes.
void applyControlOptions(const Options& o, ServoControllerConfig& controller, ServoTargetConfig& target) {
  controller.ocp.placement_weight = o.wv, controller.mpc_rate = o.mpc_rate;
  controller.mpc_iterations = o.mpc_iterations;
  if (o.wc >= 0) controller.ocp.velocity_weight = o.wc;
  if (o.integral_gain >= 0) target.integral.gain = o.integral_gain;
  target.motion.predict = !o.no_prediction;
}

ServoSceneConfig sceneConfig(const Options& o, const std::string& cache_dir) {
  ServoSceneConfig c;
  c.object_name = o.object, c.object.motion = o.motion, c.perception = !o.no_perception;
  c.localizer = o.localizer, c.localizer_latency = o.latency, c.outage_from = o.outage.first,
  c.outage_to = o.outage.second;
  if (c.perception) {
    const TriangleMesh mesh = loadObject(o.object);
    c.view_model_cache = apps::viewModelCacheFile(cache_dir, mesh),
    c.ppf_model_cache = apps::ppfModelCacheFile(cache_dir, mesh);
  }
  return c;
}

int runVirtual(const robot::Modeld& model, const Options& o, const apps::OptionTable& given) {
  const bool seconds_given = given.given("--seconds");
  ServoRunConfig vc;
  vc.duration = seconds_given ? o.seconds : 3.0;
  vc.target_step_deg = o.step_deg;
  vc.scene = sceneConfig(o, apps::viewModelCacheDir(o.cache));
  if (vc.scene.perception) vc.target_step_time = 0.5;  // after the first localization has landed
  vc.scene.object.motion =  // the step response unless a motion is asked for
      !given.given("--motion") && !vc.scene.perception ? "still" : o.motion;
  applyControlOptions(o, vc.controller, vc.target);
  vc.plant.mass_scale = o.mass_scale;
  vc.camera_rate = o.camera_rate;
  const ServoRunResult r = runServoVirtual(model, vc);
  writeVirtualServoLog(o.out, vc, r);
  std::vector<double> t, pos, rot;
  for (const auto& s : r.samples)
    t.push_back(s.t), pos.push_back(1000 * s.position_error), rot.push_back(s.rotation_error * 180 / M_PI);
  apps::plotTimeSeries((fs::path(o.out) / "virtual_error.png").string(), "camera pose error after a step",
                       "mm / deg", t, {{"position mm", pos}, {"rotation deg", rot}});
  std::printf(
      "virtual step of %.0f deg, w_v %.0f: settling time %.2f s (rotation error within 5 %% of the step), "
      "final "
      "error %.1f mm / %.2f deg, max |tau|/limit %.2f, watchdog trips %ld\n",
      o.step_deg, o.wv, r.settling_time, 1000 * r.final_position_error, r.final_rotation_error * 180 / M_PI,
      r.max_torque_ratio, r.watchdog_trips);
  std::printf("results: %s (virtual_log.csv, virtual_error.png, virtual_summary.json)\n", o.out.c_str());
  return 0;
}

}  // namespace

int main(int argc, char** argv) try {
  Options o;
  apps::OptionTable table = optionTable(o);
  if (!table.parse(argc, argv)) return 0;
  require(o.localizer == "replay" || o.localizer == "ppf", "--localizer must be replay or ppf, got '",
          o.localizer, "'");
  require(o.seconds > 0 && o.camera_rate > 0 && o.mpc_rate > 0 && o.latency >= 0 && o.camera_latency >= 0,
          "--seconds, --camera-rate and --mpc-rate must be > 0, --latency and --camera-latency >= 0");
  const robot::Modeld model = loadPanda();
  if (o.virtual_time) return runVirtual(model, o, table);

  // The results folder must be writable before ten seconds are spent; Ctrl-C / SIGTERM stop the
  // run and keep what it computed.
  requireWritableFolder(o.out);
  installStopSignalHandler();
  // The simulated arm, its hand camera and the scene; the runtime between them.
  const Eigen::VectorXd q0 = pandaReadyPose();
  ServoRuntimeConfig config;
  applyControlOptions(o, config.controller, config.target);
  config.duration = o.seconds, config.perception = !o.no_perception;
  const std::string camera_frame = config.controller.ocp.camera_frame;
  if (config.perception && !o.quiet) std::cout << "loading (or building once) the object's models...\n";
  ServoScene scene(model, camera_frame, q0, sceneConfig(o, apps::viewModelCacheDir(o.cache)));
  PlantConfig plant;
  plant.mass_scale = o.mass_scale;
  SimulatedRobot robot(model, plant, q0);
  RenderedHandCamera camera(scene, model, camera_frame, robot.truth(),
                            {o.camera_rate, o.camera_latency, o.occlusion.first, o.occlusion.second});
  ServoRuntime runtime(model, q0, scene.X_OC0(), robot, camera, scene.localizer(), scene.viewModels(),
                       config);
  runtime.setKnownObjectPose([&](double t) { return scene.objectPose(t); });
  runtime.setBeforeTracking([&](std::uint64_t k, const CameraFrame& f) {
    scene.observe(k, f.rgbd->time, f.ground_truth.front().X_CO);
  });
  std::vector<cv::Mat> overlays;
  if (!o.no_frames)
    runtime.setFrameObserver([&](const CameraFrame& f, const OltOutput& out, const SE3d&) {
      const std::vector<SE3d> estimate =
          out.poses.empty() ? std::vector<SE3d>{} : std::vector{out.poses[0].X_CO};
      overlays.push_back(apps::drawContours(f.rgbd->color, scene.camera(), scene.viewModel(),
                                            scene.X_OC0().inverse(), estimate));
    });
  runtime.start();
  for (double last = -1; !runtime.finished(); std::this_thread::sleep_for(std::chrono::milliseconds(50))) {
    if (stopRequested()) runtime.stop();
    const double done = runtime.robotTime() / o.seconds;
    if (!o.quiet && done - last >= 0.02)
      last = done,
      std::printf("\r[%-40s] %3.0f %%", std::string(std::size_t(40 * done), '#').c_str(), 100 * done),
      std::fflush(stdout);
  }
  const ServoRuntimeResult r = runtime.wait();
  if (!o.quiet) std::printf("\r%60s\r", "");
  if (!r.error.empty()) throw std::runtime_error(r.error);

  // ---- Results: logs and summary (library), plots and video (here).
  const auto truth = [&](double t) { return scene.objectPose(t) * scene.X_OC0(); };
  const ServoSummary summary = summarizeServoRun(model, camera_frame, r, truth, robot.latenessMicroseconds());
  nlohmann::json extra = {{"object", o.object},
                          {"motion", o.motion},
                          {"mass_scale", o.mass_scale},
                          {"camera_latency_s", o.camera_latency},
                          {"localizer", o.localizer},
                          {"localizer_outage_s", {o.outage.first, o.outage.second}},
                          {"occlusion_s", {o.occlusion.first, o.occlusion.second}},
                          {"robot_thread_realtime_priority", robot.realtimePriority()},
                          {"render_ms_median", 1000 * quantile(camera.renderSeconds(), 0.5)},
                          {"interrupted_by_signal", stopSignal()}};
  writeServoLogs(o.out, r, summary, extra.dump());
  const ServoSeries series = servoSeries(summary);
  apps::plotTimeSeries((fs::path(o.out) / "error.png").string(), "camera pose error vs its reference",
                       "mm / deg", series.t,
                       {{"position mm", series.position_mm}, {"rotation deg", series.rotation_deg}});
  apps::plotTimeSeries((fs::path(o.out) / "torques.png").string(), "joint torques", "N m", series.t,
                       series.tau);
  if (config.perception)
    apps::plotTimeSeries((fs::path(o.out) / "perception_error.png").string(),
                         "estimated object position error", "mm", series.perception_t,
                         {{"OLT", series.estimate_mm}});
  apps::writeMjpegAvi((fs::path(o.out) / "camera.avi").string(), overlays, o.camera_rate);
  std::printf("panda_servo: %.1f s of a simulated Panda following a %s %s%s\n", r.duration, o.motion.c_str(),
              o.object.c_str(), config.perception ? " seen through OLT" : " (object pose known)");
  std::cout << summary.text();
  std::printf("results in %s: log.csv, perception.csv, error.png, torques.png%s, summary.json%s\n",
              o.out.c_str(), config.perception ? ", perception_error.png" : "",
              overlays.empty() ? "" : ", camera.avi (camera view: estimate green, target blue)");
  return stopSignal() ? 128 + stopSignal() : 0;
} catch (const std::exception& e) {
  std::cerr << "panda_servo: " << e.what() << "\n";
  return 1;
}
