// panda_servo: a simulated Franka Panda with an eye-in-hand RGB-D camera keeps its view of a
// moving object. The loop is the library's ServoRuntime (runtime/servo_runtime.hpp) over the
// simulated robot and hand camera (sim/); this file is the command line and the reporting.
// --virtual runs the deterministic virtual-time loop instead (the step-response experiment).
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <sstream>
#include <thread>

#include <nlohmann/json.hpp>

#include "command_line.hpp"
#include "dataset_models.hpp"
#include "mjpeg_avi.hpp"
#include "plot.hpp"
#include "poseservo/core/config.hpp"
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
         mass_scale = 1.02, camera_latency = 0, wc = 0, integral_gain = 3;
  int mpc_iterations = 1, mpc_priority = 70;
  std::vector<int> control_cpus, perception_cpus;
  std::vector<double> wv_sweep;
  std::string config;  ///< YAML ServoRuntimeConfig (controller, target, olt, ...); options override it
  std::pair<double, double> outage{-1, -1}, occlusion{-1, -1};
  std::string object = "textured_box", motion = "drift", out = "panda_servo_results", cache,
              localizer = "replay", sim = "own";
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
      .text("--config", o.config, "YAML file of ServoRuntimeConfig fields (controller, target, olt, ...)",
            "FILE")
      .number("--camera-rate", o.camera_rate, "Hz (30)")
      .number("--mpc-rate", o.mpc_rate, "Hz (100)")
      .number("--mpc-iterations", o.mpc_iterations, "FDDP iterations per MPC step (1)")
      .number("--mpc-priority", o.mpc_priority,
              "SCHED_FIFO priority of the MPC thread, when allowed; 0: normal (70)")
      .numbers("--control-cpus", o.control_cpus, "CPUs of the robot and MPC threads (any)")
      .numbers("--perception-cpus", o.perception_cpus,
               "CPUs of the camera, tracker and localizer threads (any)")
      .number("--wv", o.wv, "camera placement weight w_v (100)")
      .number("--wc", o.wc, "camera velocity weight w_c (0: no such term)")
      .number("--integral-gain", o.integral_gain, "1/s, integral action on the camera pose; 0: off (3)")
      .flag("--no-prediction", o.no_prediction, "servo on the newest estimate, no object-motion prediction")
      .number("--latency", o.latency, "s per replayed localization (0.25)")
      .number("--step", o.step_deg, "--virtual: step of the desired view, deg (30)")
      .number("--mass-scale", o.mass_scale, "plant link masses x this (1.02)")
      .text("--sim", o.sim,
            "the arm's simulator and camera: own (RK4 on the project's dynamics, ray-cast images) | mujoco "
            "(1 kHz mj_step, images rendered by MuJoCo)")
      .number("--camera-latency", o.camera_latency, "s from capture to delivery (0)")
      .range("--localizer-outage", o.outage, "s: the localizer finds nothing on frames captured then")
      .range("--occlusion", o.occlusion, "s: a bar sweeps between camera and object")
      .text("--localizer", o.localizer, "replay (recorded CosyPose errors) | ppf (mesh-only, on the frames)")
      .text("--cache", o.cache, "view-model cache folder (~/.cache/poseservo/view_models)", "DIR")
      .flag("--virtual", o.virtual_time, "deterministic virtual time")
      .numbers("--wv-sweep", o.wv_sweep,
               "--virtual: the step response for each w_v, plotted together (the paper's Fig. 6)")
      .flag("--no-perception", o.no_perception, "servo on the known object pose")
      .flag("--no-frames", o.no_frames, "no camera.avi")
      .flag("--quiet", o.quiet, "no progress bar");
  return t;
}

/// The runtime's configuration: the --config file's fields over the defaults, then the options
/// that were given on the command line (the virtual loop uses its controller and target parts).
ServoRuntimeConfig runtimeConfig(const Options& o, const apps::OptionTable& given) {
  ServoRuntimeConfig c = o.config.empty() ? ServoRuntimeConfig{} : loadConfig<ServoRuntimeConfig>(o.config);
  if (o.config.empty() || given.given("--wv")) c.controller.ocp.placement_weight = o.wv;
  if (o.config.empty() || given.given("--mpc-rate")) c.controller.mpc_rate = o.mpc_rate;
  if (given.given("--mpc-iterations")) c.controller.mpc_iterations = o.mpc_iterations;
  if (o.config.empty() || given.given("--mpc-priority")) c.mpc_priority = o.mpc_priority;
  if (given.given("--control-cpus")) c.control_cpus = o.control_cpus;
  if (given.given("--perception-cpus")) c.perception_cpus = o.perception_cpus;
  if (given.given("--wc")) c.controller.ocp.velocity_weight = o.wc;
  if (given.given("--integral-gain")) c.target.integral.gain = o.integral_gain;
  if (o.no_prediction) c.target.motion.predict = false;
  return c;
}

ServoSceneConfig sceneConfig(const Options& o, const std::string& cache_dir) {
  ServoSceneConfig c;
  c.object_name = o.object, c.object.motion = o.motion, c.perception = !o.no_perception;
  c.localizer = o.localizer, c.localizer_latency = o.latency, c.outage_from = o.outage.first,
  c.outage_to = o.outage.second;
  if (c.perception) c.renderer = o.sim;  // MuJoCo's arm is seen through MuJoCo's camera
  if (c.perception) {
    const TriangleMesh mesh = loadObject(o.object);
    c.view_model_cache = apps::viewModelCacheFile(cache_dir, mesh),
    c.ppf_model_cache = apps::ppfModelCacheFile(cache_dir, mesh);
  }
  return c;
}

ServoRunConfig virtualConfig(const Options& o, const apps::OptionTable& given) {
  ServoRunConfig vc;
  vc.duration = given.given("--seconds") ? o.seconds : 3.0;
  vc.target_step_deg = o.step_deg;
  vc.scene = sceneConfig(o, apps::viewModelCacheDir(o.cache));
  if (vc.scene.perception) vc.target_step_time = 0.5;  // after the first localization has landed
  vc.scene.object.motion =                             // the step response unless a motion is asked for
      !given.given("--motion") && !vc.scene.perception ? "still" : o.motion;
  const ServoRuntimeConfig runtime = runtimeConfig(o, given);
  vc.controller = runtime.controller, vc.target = runtime.target, vc.olt = runtime.olt;
  vc.plant.mass_scale = o.mass_scale, vc.plant.engine = o.sim;
  vc.camera_rate = o.camera_rate, vc.camera_latency = o.camera_latency;
  return vc;
}

void printStep(const Options& o, double wv, const ServoRunResult& r) {
  std::printf(
      "virtual step of %.0f deg, w_v %.0f: settling time %.2f s (rotation error within 5 %% of the step), "
      "final error %.1f mm / %.2f deg, max |tau|/limit %.2f, watchdog trips %ld\n",
      o.step_deg, wv, r.settling_time, 1000 * r.final_position_error, r.final_rotation_error * 180 / M_PI,
      r.max_torque_ratio, r.watchdog_trips);
}

/// The paper's Fig. 6: the camera's translation error after the step, one curve per w_v.
int runWvSweep(const robot::Modeld& model, const Options& o, const apps::OptionTable& given) {
  createFolder(o.out);
  std::vector<double> t;
  std::vector<std::pair<std::string, std::vector<double>>> curves;
  std::ostringstream csv;
  csv << "w_v,settling_time_s,final_position_error_mm,final_rotation_error_deg\n";
  ServoRunConfig vc = virtualConfig(o, given);  // once: it reads the --config file and the object
  for (double wv : o.wv_sweep) {
    require(wv > 0, "--wv-sweep: every w_v must be > 0, got ", wv);
    vc.controller.ocp.placement_weight = wv;
    const ServoRunResult r = runServoVirtual(model, vc);
    printStep(o, wv, r);
    std::vector<double> after_step, error;
    for (const auto& s : r.samples)
      if (s.t >= vc.target_step_time)
        after_step.push_back(s.t - vc.target_step_time), error.push_back(1000 * s.position_error);
    t = after_step;
    char name[32];
    std::snprintf(name, sizeof name, "w_v = %g", wv);
    curves.emplace_back(name, error);
    csv << wv << ',' << r.settling_time << ',' << 1000 * r.final_position_error << ','
        << r.final_rotation_error * 180 / M_PI << '\n';
  }
  apps::plotTimeSeries((fs::path(o.out) / "wv_sweep.png").string(),
                       "translation error after the step of the desired view", "mm", t, curves);
  writeFileAtomically((fs::path(o.out) / "wv_sweep.csv").string(), csv.str());
  std::printf("results: %s (wv_sweep.png, wv_sweep.csv)\n", o.out.c_str());
  return 0;
}

int runVirtual(const robot::Modeld& model, const Options& o, const apps::OptionTable& given) {
  if (!o.wv_sweep.empty()) return runWvSweep(model, o, given);
  const ServoRunConfig vc = virtualConfig(o, given);
  const ServoRunResult r = runServoVirtual(model, vc);
  writeVirtualServoLog(o.out, vc, r);
  std::vector<double> t, pos, rot;
  for (const auto& s : r.samples)
    t.push_back(s.t), pos.push_back(1000 * s.position_error), rot.push_back(s.rotation_error * 180 / M_PI);
  apps::plotTimeSeries((fs::path(o.out) / "virtual_error.png").string(), "camera pose error after a step",
                       "mm / deg", t, {{"position mm", pos}, {"rotation deg", rot}});
  printStep(o, vc.controller.ocp.placement_weight, r);
  std::printf("camera error (second half): median %.1f mm, p90 %.1f mm; torque-rate RMS %.2f N m/s\n",
              1000 * r.position_error_median, 1000 * r.position_error_p90, r.torque_rate_rms);
  if (o.sim == "mujoco")
    std::printf("arm touched the table or the object in %ld of the %.0f periods (MuJoCo contacts)\n",
                r.contact_periods, vc.duration / vc.plant.dt);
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
  require(o.wc >= 0 && o.integral_gain >= 0 && o.wv > 0,
          "--wc and --integral-gain must be >= 0 and --wv > 0, got ", o.wc, ", ", o.integral_gain, " and ",
          o.wv);
  require(o.mpc_iterations >= 1, "--mpc-iterations must be >= 1, got ", o.mpc_iterations);
  require(o.mpc_priority >= 0 && o.mpc_priority <= 98, "--mpc-priority must be in 0..98, got ",
          o.mpc_priority);
  const robot::Modeld model = loadPanda();
  if (o.virtual_time) return runVirtual(model, o, table);

  // The results folder must be writable before ten seconds are spent; Ctrl-C / SIGTERM stop the
  // run and keep what it computed.
  requireWritableFolder(o.out);
  installStopSignalHandler();
  // The simulated arm, its hand camera and the scene; the runtime between them.
  const Eigen::VectorXd q0 = pandaReadyPose();
  ServoRuntimeConfig config = runtimeConfig(o, table);
  config.duration = o.seconds, config.perception = !o.no_perception;
  const std::string camera_frame = config.controller.ocp.camera_frame;
  if (config.perception && !o.quiet) std::cout << "loading (or building once) the object's models...\n";
  ServoScene scene(model, camera_frame, q0, sceneConfig(o, apps::viewModelCacheDir(o.cache)));
  PlantConfig plant;
  plant.mass_scale = o.mass_scale, plant.engine = o.sim;
  SimulatedRobot robot(model, plant, q0, plantWorld(scene),
                       [&scene](double t) { return scene.objectPose(t); });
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
                          {"sim", o.sim},
                          {"camera_latency_s", o.camera_latency},
                          {"localizer", o.localizer},
                          {"localizer_outage_s", {o.outage.first, o.outage.second}},
                          {"occlusion_s", {o.occlusion.first, o.occlusion.second}},
                          {"robot_thread_realtime_priority", robot.realtimePriority()},
                          {"arm_contact_periods", robot.contactPeriods()},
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
  std::printf("panda_servo: %.1f s of a simulated Panda (%s) following a %s %s%s\n", r.duration,
              o.sim == "mujoco" ? "MuJoCo" : "own simulator", o.motion.c_str(), o.object.c_str(),
              config.perception ? " seen through OLT" : " (object pose known)");
  std::cout << summary.text();
  if (o.sim == "mujoco")
    std::printf("arm touched the table or the object in %ld of the robot's periods (MuJoCo contacts)\n",
                robot.contactPeriods());
  std::printf("results in %s: log.csv, perception.csv, error.png, torques.png%s, summary.json%s\n",
              o.out.c_str(), config.perception ? ", perception_error.png" : "",
              overlays.empty() ? "" : ", camera.avi (camera view: estimate green, target blue)");
  return stopSignal() ? 128 + stopSignal() : 0;
} catch (const std::exception& e) {
  std::cerr << "panda_servo: " << e.what() << "\n";
  return 1;
}
