// panda_servo: a simulated Franka Panda with an eye-in-hand RGB-D camera keeps its view of a
// moving object, the whole pipeline in one process on threads joined by lock-free buffers:
//
//   robot thread (1 kHz): plant RK4 + Riccati feedback + watchdog   --LatestValue<state>-->  camera, MPC
//   camera thread (30 Hz): renders the hand camera's RGB-D frame    --SpscRingBuffer-->     perception
//   perception thread: OLT main tracker (+ its localizer/corrector worker thread)
//                                                                   --LatestValue<object>--> MPC
//   MPC thread (100 Hz): FDDP on the servo OCP                      --LatestValue<command>-> robot thread
//
// --virtual runs the deterministic virtual-time loop with the object pose known instead (the
// step-response experiment). Results (CSV, plots, camera frames with contours, summary JSON) go
// to --out.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <thread>
#include <tuple>

#include <pthread.h>
#include <sched.h>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "command_line.hpp"
#include "dataset_models.hpp"
#include "mjpeg_avi.hpp"
#include "poseservo/core/data_path.hpp"
#include "poseservo/core/latest_value.hpp"
#include "poseservo/core/ring_buffer.hpp"
#include "poseservo/geometry/primitives.hpp"
#include "poseservo/perception/olt.hpp"
#include "poseservo/perception/ppf_localizer.hpp"
#include "poseservo/render/renderer.hpp"
#include "poseservo/render/sensor.hpp"
#include "poseservo/robot/kinematics.hpp"
#include "poseservo/sim/panda_servo.hpp"

namespace fs = std::filesystem;
using namespace poseservo;
using WallClock = std::chrono::steady_clock;

namespace {

void usage() {
  std::cout
      << "usage: panda_servo [--seconds 10] [--object textured_box] [--motion drift|still|handheld|steps]\n"
         "                   [--out panda_servo_results] [--camera-rate 30] [--mpc-rate 100] [--wv 100]\n"
         "                   [--latency 0.25] [--mass-scale 1.02] [--camera-latency 0] [--localizer-outage "
         "FROM,TO]\n"
         "                   [--occlusion FROM,TO] [--localizer replay|ppf] [--no-perception] [--no-frames] "
         "[--quiet]\n"
         "       panda_servo --virtual [--no-perception] [--step 30] [--seconds 3] [--wv 100] [--motion M] "
         "[--out DIR]\n"
         "Real time (default): camera -> OLT (tracker + replayed CosyPose-like localizer) -> MPC -> 1 kHz\n"
         "Riccati feedback -> simulated Panda. --virtual: deterministic virtual time (same output every "
         "run).\n"
         "--localizer ppf: the mesh-only PPF localizer finds the object in the frames instead of replaying\n"
         "recorded CosyPose errors on the ground truth.\n";
}

// Line plot of several series against time.
void plotSeries(const std::string& path, const std::string& title, const std::string& unit,
                const std::vector<double>& t,
                const std::vector<std::pair<std::string, std::vector<double>>>& series) {
  const int w = 720, h = 360, left = 70, right = 150, top = 35, bottom = 40;
  cv::Mat image(h, w, CV_8UC3, cv::Scalar::all(255));
  const int pw = w - left - right, ph = h - top - bottom;
  double lo = 0, hi = 1e-9;
  for (const auto& s : series)
    for (double v : s.second)
      if (std::isfinite(v)) lo = std::min(lo, v), hi = std::max(hi, v);
  const double t0 = t.empty() ? 0 : t.front(), t1 = t.empty() ? 1 : std::max(t.back(), t0 + 1e-9);
  auto X = [&](double x) { return left + int(pw * (x - t0) / (t1 - t0)); };
  auto Y = [&](double y) { return top + ph - int(ph * (y - lo) / (hi - lo)); };
  cv::rectangle(image, cv::Rect(left, top, pw, ph), cv::Scalar::all(0));
  char label[64];
  for (int k = 0; k <= 4; ++k) {
    const double y = lo + (hi - lo) * k / 4.0;
    std::snprintf(label, sizeof label, "%.3g", y);
    cv::putText(image, label, {5, Y(y) + 4}, cv::FONT_HERSHEY_SIMPLEX, 0.4, cv::Scalar::all(0));
    cv::line(image, {left, Y(y)}, {left + pw, Y(y)}, cv::Scalar::all(225));
    const double x = t0 + (t1 - t0) * k / 4.0;
    std::snprintf(label, sizeof label, "%.1f s", x);
    cv::putText(image, label, {X(x) - 15, top + ph + 18}, cv::FONT_HERSHEY_SIMPLEX, 0.4, cv::Scalar::all(0));
  }
  cv::putText(image, title + " (" + unit + ")", {left, 22}, cv::FONT_HERSHEY_SIMPLEX, 0.5,
              cv::Scalar::all(0));
  const cv::Scalar colors[] = {{200, 80, 30}, {30, 150, 30}, {30, 30, 200}, {150, 30, 150},
                               {0, 140, 200}, {120, 120, 0}, {0, 0, 0}};
  for (std::size_t s = 0; s < series.size(); ++s) {
    std::vector<cv::Point> line;
    for (std::size_t i = 0; i < t.size() && i < series[s].second.size(); ++i)
      if (std::isfinite(series[s].second[i])) line.emplace_back(X(t[i]), Y(series[s].second[i]));
    cv::polylines(image, line, false, colors[s % 7], 1, cv::LINE_AA);
    cv::putText(image, series[s].first, {left + pw + 10, top + 15 + 18 * int(s)}, cv::FONT_HERSHEY_SIMPLEX,
                0.42, colors[s % 7]);
  }
  if (!cv::imwrite(path, image)) throw InputError({path, -1, {}}, "cannot write the plot");
}

struct StampedState {
  double t = 0;
  Eigen::VectorXd x;
};
struct ObjectEstimate {
  double t = -1;  // capture time; < 0: none yet
  SE3d X_BO;
  bool lost = true;
};
struct CameraFrame {
  std::shared_ptr<const RgbdFrame> rgbd;
  SE3d X_BC, X_CO_true;
};

struct Sample {  // robot thread, 100 Hz
  double t = 0, position_error = 0, rotation_error = 0, torque_ratio = 0;
  int mode = 0;
  double tau[7] = {};
};
struct PerceptionSample {
  double t = 0, latency_ms = 0, position_error = std::nan(""), rotation_error = std::nan(""), quality = 0;
  int source = -1;
  bool lost = true;
};

int runVirtual(const robot::Modeld& model, const ServoRunConfig& config, const std::string& out_dir) {
  const double step_deg = config.target_step_deg, wv = config.controller.ocp.placement_weight;
  const ServoRunResult r = runServoVirtual(model, config);
  fs::create_directories(out_dir);
  std::ofstream csv(fs::path(out_dir) / "virtual_log.csv");
  csv << "t,position_error_m,rotation_error_rad,estimate_error_m,max_torque_ratio,mode\n";
  std::vector<double> t, pos, rot;
  for (const auto& s : r.samples) {
    csv << s.t << ',' << s.position_error << ',' << s.rotation_error << ',' << s.estimate_error << ','
        << s.max_torque_ratio << ',' << int(s.mode) << '\n';
    t.push_back(s.t), pos.push_back(1000 * s.position_error), rot.push_back(s.rotation_error * 180 / M_PI);
  }
  plotSeries((fs::path(out_dir) / "virtual_error.png").string(), "camera pose error after a step", "mm / deg",
             t, {{"position mm", pos}, {"rotation deg", rot}});
  nlohmann::json j = {{"step_deg", step_deg},
                      {"w_v", wv},
                      {"settling_time_s", r.settling_time},
                      {"final_position_error_m", r.final_position_error},
                      {"final_rotation_error_deg", r.final_rotation_error * 180 / M_PI},
                      {"max_torque_ratio", r.max_torque_ratio},
                      {"watchdog_trips", r.watchdog_trips},
                      {"perception", config.perception},
                      {"motion", config.object.motion},
                      {"frames", r.frames},
                      {"lost_frames", r.lost_frames}};
  std::ofstream(fs::path(out_dir) / "virtual_summary.json") << j.dump(2) << "\n";
  std::printf(
      "virtual step of %.0f deg, w_v %.0f: settling time %.2f s (rotation error within 5 %% of the step), "
      "final error %.1f mm / %.2f deg, max |tau|/limit %.2f, watchdog trips %ld\n",
      step_deg, wv, r.settling_time, 1000 * r.final_position_error, r.final_rotation_error * 180 / M_PI,
      r.max_torque_ratio, r.watchdog_trips);
  if (config.perception) {
    std::vector<double> est;
    for (const auto& s : r.samples)
      if (std::isfinite(s.estimate_error)) est.push_back(1000 * s.estimate_error);
    std::printf(
        "  seen through OLT (virtual time): %ld frames, %ld without a usable pose; object estimate error "
        "median %.1f mm, p90 %.1f mm\n",
        r.frames, r.lost_frames, apps::percentile(est, 0.5), apps::percentile(est, 0.9));
  }
  std::printf("results: %s (virtual_log.csv, virtual_error.png, virtual_summary.json)\n", out_dir.c_str());
  return 0;
}

}  // namespace

int main(int argc, char** argv) try {
  double seconds = 10, camera_rate = 30, mpc_rate = 100, wv = 100, latency = 0.25, step_deg = 30,
         mass_scale = 1.02, camera_latency = 0, outage_from = -1, outage_to = -1, occlusion_from = -1,
         occlusion_to = -1;
  std::string object_name = "textured_box", motion = "drift", out_dir = "panda_servo_results", cache_option,
              localizer_kind = "replay";
  bool virtual_time = false, perception = true, save_frames = true, quiet = false, seconds_given = false;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) throw InvalidArgument("option " + a + " needs a value");
      return argv[++i];
    };
    if (a == "--seconds")
      seconds = apps::parseNumber<double>(a, value()), seconds_given = true;
    else if (a == "--object")
      object_name = value();
    else if (a == "--motion")
      motion = value();
    else if (a == "--out")
      out_dir = value();
    else if (a == "--camera-rate")
      camera_rate = apps::parseNumber<double>(a, value());
    else if (a == "--mpc-rate")
      mpc_rate = apps::parseNumber<double>(a, value());
    else if (a == "--wv")
      wv = apps::parseNumber<double>(a, value());
    else if (a == "--latency")
      latency = apps::parseNumber<double>(a, value());
    else if (a == "--step")
      step_deg = apps::parseNumber<double>(a, value());
    else if (a == "--mass-scale")
      mass_scale = apps::parseNumber<double>(a, value());
    else if (a == "--localizer")
      localizer_kind = value();
    else if (a == "--occlusion")
      std::tie(occlusion_from, occlusion_to) = apps::parseRange(a, value());
    else if (a == "--camera-latency")
      camera_latency = apps::parseNumber<double>(a, value());
    else if (a == "--localizer-outage")
      std::tie(outage_from, outage_to) = apps::parseRange(a, value());
    else if (a == "--cache")
      cache_option = value();
    else if (a == "--virtual")
      virtual_time = true;
    else if (a == "--no-perception")
      perception = false;
    else if (a == "--no-frames")
      save_frames = false;
    else if (a == "--quiet")
      quiet = true;
    else if (a == "--help" || a == "-h")
      return usage(), 0;
    else
      throw InvalidArgument("unknown option " + a + " (see --help)");
  }
  require(localizer_kind == "replay" || localizer_kind == "ppf", "--localizer must be replay or ppf, got '",
          localizer_kind, "'");
  require(seconds > 0 && camera_rate > 0 && mpc_rate > 0 && latency >= 0,
          "--seconds, --camera-rate and --mpc-rate must be > 0");
  robot::BuildOptions options;
  options.locked_joints = {{"panda_finger_joint1", 0.02}, {"panda_finger_joint2", 0.02}};
  const robot::Modeld model = robot::buildModelFromUrdf(dataPath("panda.urdf"), options);
  if (virtual_time) {
    ServoRunConfig vc;
    vc.duration = seconds_given ? seconds : 3.0;
    vc.target_step_deg = step_deg;
    if (perception) vc.target_step_time = 0.5;  // after the first localization has landed
    vc.controller.ocp.placement_weight = wv;
    vc.controller.mpc_rate = mpc_rate;
    vc.plant.mass_scale = mass_scale;
    vc.object.motion =
        motion == "drift" && !perception ? "still" : motion;  // the step response: object still
    vc.perception = perception;
    vc.object_name = object_name;
    vc.camera_rate = camera_rate;
    vc.localizer_latency = latency;
    vc.localizer = localizer_kind;
    if (fs::is_directory("../shared/data/ycbv_keyframe_poses"))
      vc.localizer_errors = "../shared/data/ycbv_keyframe_poses";
    if (perception) {
      const std::string cache = apps::viewModelCacheDir(cache_option);
      fs::create_directories(cache);
      const TriangleMesh mesh = loadObject(object_name);
      vc.view_model_cache =
          (fs::path(cache) / (std::to_string(ViewModel::cacheKey(mesh, {})) + ".psvm")).string();
      vc.ppf_model_cache = apps::ppfModelCacheFile(cache, mesh);
    }
    return runVirtual(model, vc, out_dir);
  }

  // ---- The scene: the object upright on a table, 0.5 m below the camera at the ready pose.
  const Eigen::VectorXd q0 = pandaReadyPose();
  Eigen::VectorXd x_rest = Eigen::VectorXd::Zero(14);
  x_rest.head(7) = q0;
  ServoControllerConfig controller;
  controller.ocp.placement_weight = wv;
  controller.mpc_rate = mpc_rate;
  control::ServoProblem servo(model, controller.ocp, x_rest);
  auto cameraPose = [&](robot::Datad& data, const Eigen::VectorXd& q) {
    robot::forwardKinematics(servo.model(), data, q);
    return robot::updateFramePlacement(servo.model(), data, servo.cameraFrame());
  };
  robot::Datad setup_data(servo.model());
  const SE3d X_BC0 = cameraPose(setup_data, q0);
  const auto mesh = std::make_shared<const TriangleMesh>(loadObject(object_name));
  const Eigen::Vector3f lo = mesh->vertices.rowwise().minCoeff();
  const Eigen::Vector3d p_object = X_BC0 * Eigen::Vector3d(0, 0, 0.5);
  const SE3d X_BO0 = SE3d::fromTranslation(p_object);  // upright, aligned with the base
  const SE3d X_OC_desired = X_BO0.inverse() * X_BC0;
  ObjectMotionConfig object_motion;
  object_motion.motion = motion;
  objectPose(object_motion, X_BO0, 0.0);  // validates the motion name
  RenderScene scene;
  const int object_instance = scene.addInstance(scene.addMesh(mesh), X_BO0);
  // A grey bar that can pass between the camera and the object (--occlusion).
  const int occluder = scene.addInstance(
      scene.addMesh(std::make_shared<const TriangleMesh>(makeBox(Eigen::Vector3f(0.05f, 0.4f, 0.05f)))),
      SE3d());
  scene.setVisible(occluder, false);
  BackgroundPlane table;
  table.offset = p_object.z() + double(lo.z());
  TextureConfig wood;
  wood.pattern = "wood", wood.seed = 3;
  table.material.texture = makeTexture(wood);
  scene.setBackgroundPlane(table);
  scene.commit();
  CameraIntrinsics intrinsics;
  intrinsics.width = 320, intrinsics.height = 240, intrinsics.fx = intrinsics.fy = 300;
  intrinsics.cx = 159.5, intrinsics.cy = 119.5;
  const PinholeCamerad camera(intrinsics);
  RenderSettings render_settings;
  render_settings.shadows = false;
  const Renderer renderer(render_settings);

  // ---- Perception: OLT over the tracker and a localizer replaying CosyPose-like errors.
  std::shared_ptr<const ViewModel> view_model;
  if (perception) {
    const std::string cache = apps::viewModelCacheDir(cache_option);
    fs::create_directories(cache);
    const std::string file =
        (fs::path(cache) / (std::to_string(ViewModel::cacheKey(*mesh, {})) + ".psvm")).string();
    if (!fs::exists(file) && !quiet)
      std::cout << "building the tracker's view model of " << object_name << " (once)...\n";
    view_model = std::make_shared<const ViewModel>(ViewModel::loadOrBuild(*mesh, {}, file));
  }
  PoseErrorSamples errors = fs::is_directory("../shared/data/ycbv_keyframe_poses")
                                ? readKeyframeErrors("../shared/data/ycbv_keyframe_poses")
                                : gaussianErrors(2.9 * M_PI / 180.0 / 1.54, 0.0071 / 1.54, 0.015, 20000, 1);
  ReplayLocalizerConfig replay_config;
  replay_config.latency = latency;
  ReplayLocalizer localizer(errors, replay_config);
  // --localizer ppf: the mesh-only localizer on the frames themselves (an outage still hides them).
  std::unique_ptr<PpfLocalizer> ppf;
  if (perception && localizer_kind == "ppf") {
    ppf = std::make_unique<PpfLocalizer>(camera);
    ppf->addObject(1,
                   std::make_shared<const PpfModel>(PpfModel::loadOrBuild(
                       *mesh, {}, apps::ppfModelCacheFile(apps::viewModelCacheDir(cache_option), *mesh))),
                   view_model);
  }
  struct ChosenLocalizer final : Localizer {
    ReplayLocalizer& replay;
    PpfLocalizer* ppf;
    double outage_from, outage_to;
    ChosenLocalizer(ReplayLocalizer& r, PpfLocalizer* p, double from, double to)
        : replay(r), ppf(p), outage_from(from), outage_to(to) {}
    std::vector<Detection> localize(const LocalizerInput& input) override {
      if (!ppf) return replay.localize(input);
      const double tc = input.frame ? input.frame->time : 0.0;
      if (tc >= outage_from && tc < outage_to) return {};
      return ppf->localize(input);
    }
  } chosen(localizer, ppf.get(), outage_from, outage_to);
  OltScheduler<Localizer, Tracker> olt(
      chosen, [&] { return Tracker(camera); }, [&](int) { return view_model; });

  // ---- Buffers between the threads.
  LatestValue<StampedState> state_to_mpc, state_to_camera;  // one reader each
  LatestValue<ObjectEstimate> object_slot;
  LatestValue<control::RiccatiCommand<double>> command_slot;
  SpscRingBuffer<std::shared_ptr<const CameraFrame>> frames(4, OverflowPolicy::overwrite_oldest);
  std::atomic<bool> running{true}, track_lost{true};
  const std::size_t ticks = std::size_t(std::lround(seconds * 1000.0));
  std::vector<Sample> samples(ticks / 10 + 2);
  std::vector<double> lateness_us(ticks + 1, 0.0), mpc_ms, render_ms;
  std::vector<PerceptionSample> perception_log;
  std::vector<cv::Mat> overlays;
  std::atomic<std::size_t> ticks_done{0};
  long watchdog_trips = 0, rejected_jumps = 0;
  bool realtime_priority = false;
  double max_torque_ratio = 0;
  const auto start = WallClock::now();
  auto now = [&] { return std::chrono::duration<double>(WallClock::now() - start).count(); };
  state_to_mpc.write({0.0, x_rest});
  state_to_camera.write({0.0, x_rest});

  // Robot thread: the simulated arm and the 1 kHz torque law, as a robot driver's control callback.
  std::thread robot_thread([&] {
    // Best effort: a real-time priority, as a robot driver's control thread would have (needs the
    // privilege; without it the thread runs at normal priority and the jitter figures say so).
    sched_param param{};
    param.sched_priority = 80;
    realtime_priority = pthread_setschedparam(pthread_self(), SCHED_FIFO, &param) == 0;
    PlantConfig plant_config;
    plant_config.mass_scale = mass_scale;
    SimulatedPanda plant(model, plant_config, q0);
    TorqueLaw law(servo.model(), controller, q0);
    robot::Datad data(servo.model());
    Eigen::VectorXd tau(7);
    for (std::size_t k = 0; k <= ticks && running.load(); ++k) {
      const auto due = start + std::chrono::microseconds(std::int64_t(k) * 1000);
      std::this_thread::sleep_until(due);
      lateness_us[k] = std::chrono::duration<double, std::micro>(WallClock::now() - due).count();
      const double t = double(k) * 1e-3;  // the robot's clock
      const Eigen::VectorXd x = plant.state();
      command_slot.refresh();
      const control::RiccatiCommand<double>* command =
          command_slot.hasValue() ? &command_slot.current() : nullptr;
      const TorqueLaw::Mode mode = law.evaluate(t, x, command, perception && track_lost.load(), tau);
      if (k % 10 == 0) {
        Sample& s = samples[k / 10];
        const SE3d X_BC_ref = objectPose(object_motion, X_BO0, t) * X_OC_desired;
        const SE3d error = X_BC_ref.inverse() * cameraPose(data, x.head(7));
        s.t = t, s.position_error = error.translation().norm(),
        s.rotation_error = error.rotation().log().norm();
        s.torque_ratio = (tau.cwiseAbs().array() / model.effort_limit.array()).maxCoeff();
        s.mode = int(mode);
        for (int i = 0; i < 7; ++i) s.tau[i] = tau[i];
        max_torque_ratio = std::max(max_torque_ratio, s.torque_ratio);
      }
      plant.step(tau);
      const auto fill = [&](StampedState& s) { s.t = t + 1e-3, s.x = plant.state(); };
      state_to_mpc.writeWith(fill);
      state_to_camera.writeWith(fill);
      ticks_done.store(k + 1);
    }
    watchdog_trips = law.watchdogTrips();
    running.store(false);
  });

  // MPC thread: solves from the newest state toward the view of the newest object estimate.
  std::thread mpc_thread([&] {
    control::MpcController mpc(servo, {}, controller.mpc_iterations);
    SE3d accepted;
    double accepted_t = -1;
    const double period = 1.0 / mpc_rate;
    for (std::size_t k = 0; running.load(); ++k) {
      std::this_thread::sleep_until(start + std::chrono::duration<double>(double(k) * period));
      const StampedState& s = state_to_mpc.latest();
      ObjectEstimate object;
      if (perception) {
        object = object_slot.latest();
        if (object.t < 0 || object.lost) continue;  // nothing to servo on
        // A jump no object makes in a few frames (a flipped estimate) is held off for half a second:
        // the arm keeps servoing on the last plausible pose; a jump that persists is accepted.
        if (accepted_t >= 0) {
          const SE3d jump = accepted.inverse() * object.X_BO;
          const bool implausible = jump.translation().norm() > 0.1 || jump.rotation().log().norm() > 0.5;
          if (implausible && object.t - accepted_t < 0.5) {
            object.X_BO = accepted;
            ++rejected_jumps;
          } else {
            accepted = object.X_BO, accepted_t = object.t;
          }
        } else {
          accepted = object.X_BO, accepted_t = object.t;
        }
      } else {
        object = {s.t, objectPose(object_motion, X_BO0, s.t), false};
      }
      const auto t0 = WallClock::now();
      if (mpc.step(Timestamp::fromSeconds(s.t), s.x, object.X_BO * X_OC_desired) == control::MpcStatus::ok)
        command_slot.write(mpc.command());
      mpc_ms.push_back(std::chrono::duration<double, std::milli>(WallClock::now() - t0).count());
    }
  });

  // Camera thread: renders what the hand camera sees.
  std::thread camera_thread([&] {
    robot::Datad data(servo.model());
    RenderImages images;
    const double period = 1.0 / camera_rate;
    for (std::size_t k = 0; running.load(); ++k) {
      std::this_thread::sleep_until(start + std::chrono::duration<double>(double(k) * period));
      if (!running.load()) break;
      const StampedState& s = state_to_camera.latest();
      const SE3d X_BC = cameraPose(data, s.x.head(7));
      const SE3d X_BO = objectPose(object_motion, X_BO0, s.t);
      scene.setPose(object_instance, X_BO);
      // The bar sweeps across the view at 0.25 m from the camera during the occlusion window.
      const bool occluding = s.t >= occlusion_from && s.t < occlusion_to;
      scene.setVisible(occluder, occluding);
      if (occluding) {
        const double phase = (s.t - occlusion_from) / (occlusion_to - occlusion_from);
        scene.setPose(occluder, X_BC * SE3d::fromTranslation({0.15 * (2.0 * phase - 1.0), 0.0, 0.25}));
      }
      scene.commit();
      const auto t0 = WallClock::now();
      renderer.render(scene, camera, X_BC, {true, false, false, true}, images);
      applyColorSensor(images.color, ColorSensorConfig{}, std::uint64_t(k) + 1);
      applyDepthSensor(images.depth, cv::Mat(), camera, DepthSensorConfig{}, std::uint64_t(k) + 1);
      render_ms.push_back(std::chrono::duration<double, std::milli>(WallClock::now() - t0).count());
      auto frame = std::make_shared<CameraFrame>();
      frame->rgbd =
          std::make_shared<const RgbdFrame>(RgbdFrame{s.t, images.color.clone(), images.depth.clone()});
      frame->X_BC = X_BC, frame->X_CO_true = X_BC.inverse() * X_BO;
      frames.push(std::move(frame));
    }
  });

  // Perception thread (this one): OLT on the newest frame.
  if (perception) olt.start();
  std::uint64_t frame_index = 0;
  double last_progress = -1;
  while (running.load()) {
    std::shared_ptr<const CameraFrame> frame;
    if (!frames.popLatest(frame)) {
      std::this_thread::sleep_for(std::chrono::microseconds(300));
    } else if (perception) {
      // Camera latency: the frame reaches perception `camera_latency` after its capture.
      if (camera_latency > 0)
        std::this_thread::sleep_until(start +
                                      std::chrono::duration<double>(frame->rgbd->time + camera_latency));
      // A localizer outage: it finds nothing on the frames captured then.
      const double tc = frame->rgbd->time;
      if (tc < outage_from || tc >= outage_to)
        localizer.setGroundTruth(frame_index, {{1, frame->X_CO_true, 1.0}});
      ++frame_index;
      const OltOutput& out = olt.processFrame(frame->rgbd);
      PerceptionSample ps;
      ps.t = frame->rgbd->time;
      ps.latency_ms = 1000.0 * (now() - frame->rgbd->time);
      ObjectEstimate estimate;
      estimate.t = frame->rgbd->time;
      if (!out.poses.empty()) {
        const OltPose& p = out.poses.front();
        estimate.X_BO = frame->X_BC * p.X_CO, estimate.lost = p.lost;
        const SE3d e = frame->X_CO_true.inverse() * p.X_CO;
        ps.position_error = e.translation().norm(), ps.rotation_error = e.rotation().log().norm();
        ps.quality = p.quality, ps.source = int(p.source), ps.lost = p.lost;
      }
      object_slot.write(estimate);
      track_lost.store(estimate.lost);
      perception_log.push_back(ps);
      if (save_frames) {
        // Estimated contour (green) and where the object should be seen (blue).
        cv::Mat overlay = frame->rgbd->color.clone();
        auto draw = [&](const SE3d& X_CO, const cv::Scalar& color) {
          const Eigen::Vector3d d = -(X_CO.rotationMatrix().transpose() * X_CO.translation());
          for (const auto& cp : view_model->views()[view_model->closestView(d)].contour) {
            Eigen::Vector2d px;
            if (camera.tryProject(X_CO * cp.p_O.cast<double>(), px, 0.01))
              cv::circle(overlay, {int(px.x()), int(px.y())}, 1, color, cv::FILLED);
          }
        };
        draw(X_OC_desired.inverse(), {255, 60, 0});
        if (!out.poses.empty()) draw(out.poses.front().X_CO, {0, 220, 0});
        overlays.push_back(overlay);
      }
    } else {
      PerceptionSample ps;
      ps.t = frame->rgbd->time, ps.latency_ms = 1000.0 * (now() - frame->rgbd->time);
      perception_log.push_back(ps);
    }
    const double done = double(ticks_done.load()) / double(ticks + 1);
    if (!quiet && done - last_progress >= 0.02) {
      last_progress = done;
      std::printf("\r[%-40s] %3.0f %%", std::string(std::size_t(40 * done), '#').c_str(), 100 * done);
      std::fflush(stdout);
    }
  }
  robot_thread.join(), mpc_thread.join(), camera_thread.join();
  olt.stop();
  if (!quiet) std::printf("\r%60s\r", "");

  // ---- Results.
  fs::create_directories(out_dir);
  std::ofstream log(fs::path(out_dir) / "log.csv");
  log << "t,position_error_m,rotation_error_rad,max_torque_ratio,mode,tau1,tau2,tau3,tau4,tau5,tau6,tau7\n";
  std::vector<double> t, pos, rot, taus[7];
  for (std::size_t i = 0; i * 10 <= ticks && i < samples.size(); ++i) {
    const Sample& s = samples[i];
    log << s.t << ',' << s.position_error << ',' << s.rotation_error << ',' << s.torque_ratio << ','
        << s.mode;
    for (double v : s.tau) log << ',' << v;
    log << '\n';
    t.push_back(s.t), pos.push_back(1000 * s.position_error), rot.push_back(s.rotation_error * 180 / M_PI);
    for (int j = 0; j < 7; ++j) taus[j].push_back(s.tau[j]);
  }
  std::ofstream plog(fs::path(out_dir) / "perception.csv");
  plog << "t_capture,latency_ms,source,quality,lost,position_error_m,rotation_error_rad\n";
  std::vector<double> pt, pe, latency_ms;
  long lost_frames = 0;
  for (const auto& p : perception_log) {
    plog << p.t << ',' << p.latency_ms << ','
         << (p.source < 0 ? "none" : poseSourceName(PoseSource(p.source))) << ',' << p.quality << ','
         << p.lost << ',' << p.position_error << ',' << p.rotation_error << '\n';
    pt.push_back(p.t), pe.push_back(1000 * p.position_error), latency_ms.push_back(p.latency_ms);
    lost_frames += p.lost;
  }
  plotSeries((fs::path(out_dir) / "error.png").string(), "camera pose error vs its reference", "mm / deg", t,
             {{"position mm", pos}, {"rotation deg", rot}});
  plotSeries((fs::path(out_dir) / "torques.png").string(), "joint torques", "N m", t,
             {{"tau1", taus[0]},
              {"tau2", taus[1]},
              {"tau3", taus[2]},
              {"tau4", taus[3]},
              {"tau5", taus[4]},
              {"tau6", taus[5]},
              {"tau7", taus[6]}});
  if (perception)
    plotSeries((fs::path(out_dir) / "perception_error.png").string(), "estimated object position error", "mm",
               pt, {{"OLT", pe}});
  if (save_frames && !overlays.empty()) {
    apps::MjpegAviWriter video((fs::path(out_dir) / "camera.avi").string(), overlays.front().cols,
                               overlays.front().rows, camera_rate);
    for (const cv::Mat& frame : overlays) video.add(frame);
    video.close();
  }
  // Feedback-loop period jitter: lateness of each 1 ms wake-up.
  std::vector<double> late(
      lateness_us.begin(),
      lateness_us.begin() + std::ptrdiff_t(std::min(ticks_done.load(), lateness_us.size())));
  const long missed = long(std::count_if(late.begin(), late.end(), [](double us) { return us > 1000.0; }));
  // Torque smoothness: RMS of the torque rate over the 100 Hz samples (N m / s, all joints).
  double rate_sq = 0;
  for (std::size_t i = 1; i < t.size(); ++i)
    for (int j = 0; j < 7; ++j) rate_sq += std::pow((taus[j][i] - taus[j][i - 1]) / 0.01, 2);
  const double torque_rate_rms = t.size() > 1 ? std::sqrt(rate_sq / double(7 * (t.size() - 1))) : 0.0;
  std::vector<double> settled_pos(pos.begin() + std::ptrdiff_t(pos.size() / 2), pos.end());
  nlohmann::json summary = {
      {"seconds", seconds},
      {"object", object_name},
      {"motion", motion},
      {"perception", perception},
      {"feedback_lateness_us",
       {{"median", apps::percentile(late, 0.5)},
        {"p99_9", apps::percentile(late, 0.999)},
        {"max", apps::percentile(late, 1.0)}}},
      {"missed_1khz_deadlines", missed},
      {"robot_thread_realtime_priority", realtime_priority},
      {"watchdog_trips", watchdog_trips},
      {"rejected_estimate_jumps", rejected_jumps},
      {"max_torque_ratio", max_torque_ratio},
      {"torque_rate_rms_nm_per_s", torque_rate_rms},
      {"mass_scale", mass_scale},
      {"camera_latency_s", camera_latency},
      {"localizer_outage_s", {outage_from, outage_to}},
      {"localizer", localizer_kind},
      {"occlusion_s", {occlusion_from, occlusion_to}},
      {"camera_error_mm_second_half",
       {{"median", apps::percentile(settled_pos, 0.5)}, {"p90", apps::percentile(settled_pos, 0.9)}}},
      {"estimate_error_mm", {{"median", apps::percentile(pe, 0.5)}, {"p90", apps::percentile(pe, 0.9)}}},
      {"perception_latency_ms",
       {{"median", apps::percentile(latency_ms, 0.5)}, {"p99", apps::percentile(latency_ms, 0.99)}}},
      {"frames", perception_log.size()},
      {"lost_frames", lost_frames},
      {"mpc_ms", {{"median", apps::percentile(mpc_ms, 0.5)}, {"p99", apps::percentile(mpc_ms, 0.99)}}},
      {"render_ms", {{"median", apps::percentile(render_ms, 0.5)}}}};
  std::ofstream(fs::path(out_dir) / "summary.json") << summary.dump(2) << "\n";
  std::printf("panda_servo: %.1f s of %s following a %s %s%s\n", seconds, "a simulated Panda", motion.c_str(),
              object_name.c_str(), perception ? " seen through OLT" : " (object pose known)");
  std::printf(
      "  camera vs reference (second half): median %.1f mm, p90 %.1f mm; max |tau|/limit %.2f; torque rate "
      "RMS %.1f N m/s\n",
      apps::percentile(settled_pos, 0.5), apps::percentile(settled_pos, 0.9), max_torque_ratio,
      torque_rate_rms);
  if (perception)
    std::printf(
        "  object estimate error: median %.1f mm, p90 %.1f mm; %zu frames, %ld lost; frame-to-pose latency "
        "median %.1f ms\n",
        apps::percentile(pe, 0.5), apps::percentile(pe, 0.9), perception_log.size(), lost_frames,
        apps::percentile(latency_ms, 0.5));
  if (rejected_jumps > 0)
    std::printf("  implausible estimate jumps held off by the MPC: %ld steps\n", rejected_jumps);
  std::printf(
      "  1 kHz loop%s: wake-up lateness median %.0f us, 99.9th percentile %.0f us, %ld missed deadlines; "
      "watchdog trips %ld\n",
      realtime_priority ? " (SCHED_FIFO)" : "", apps::percentile(late, 0.5), apps::percentile(late, 0.999),
      missed, watchdog_trips);
  std::printf("  MPC step median %.2f ms; render median %.1f ms\n", apps::percentile(mpc_ms, 0.5),
              apps::percentile(render_ms, 0.5));
  std::printf("results in %s: log.csv, perception.csv, error.png, torques.png%s, summary.json%s\n",
              out_dir.c_str(), perception ? ", perception_error.png" : "",
              save_frames ? ", camera.avi (camera view: estimate green, target blue)" : "");
  return 0;
} catch (const std::exception& e) {
  std::cerr << "panda_servo: " << e.what() << "\n";
  return 1;
}
