#include "poseservo/sim/panda_servo.hpp"

#include <algorithm>
#include <deque>
#include <filesystem>
#include <sstream>

#include <cmath>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>

#include "poseservo/core/config.hpp"
#include "poseservo/core/data_path.hpp"
#include "poseservo/core/error.hpp"
#include "poseservo/core/quantile.hpp"
#include "poseservo/geometry/primitives.hpp"
#include "poseservo/perception/olt.hpp"
#include "poseservo/perception/ppf_localizer.hpp"
#include "poseservo/render/renderer.hpp"
#include "poseservo/render/sensor.hpp"
#include "poseservo/robot/dynamics.hpp"
#include "poseservo/robot/kinematics.hpp"
#include "poseservo/runtime/servo_log.hpp"
#include "poseservo/sim/mujoco_panda.hpp"

namespace poseservo {

void readConfig(ConfigMap& map, PlantConfig& c) {
  map.field("engine", c.engine);
  if (c.engine != "own" && c.engine != "mujoco")
    throw InputError(map.location("engine"), "unknown plant engine '" + c.engine + "' (known: own, mujoco)");
  map.field("mass_scale", c.mass_scale, Range::positive(100))
      .field("damping", c.damping, Range::atLeast(0))
      .field("coulomb_friction", c.coulomb_friction, Range::atLeast(0))
      .field("dt", c.dt, Range::positive(1))
      .field("disturbance", c.disturbance)
      .field("collision_radius", c.collision_radius, Range::atLeast(0))
      .field("armature", c.armature, Range::atLeast(0));
}

void checkPlantArguments(const char* plant, const PlantConfig& config, const robot::Modeld& nominal,
                         const Eigen::VectorXd& q0) {
  require(config.mass_scale > 0 && config.damping >= 0 && config.coulomb_friction >= 0 && config.dt > 0 &&
              config.collision_radius >= 0 && config.armature >= 0,
          plant,
          ": PlantConfig needs mass_scale > 0, damping >= 0, coulomb_friction >= 0, dt > 0, "
          "collision_radius >= 0 and armature >= 0");
  require(q0.size() == nominal.nq && q0.allFinite(), plant, ": q0 must have ", nominal.nq, " finite entries");
  require(config.disturbance.size() == 0 ||
              (config.disturbance.size() == nominal.nv && config.disturbance.allFinite()),
          plant, ": PlantConfig.disturbance must be empty or have ", nominal.nv, " finite entries, got ",
          config.disturbance.size());
}

// ---- SimulatedPanda ----------------------------------------------------------------------------

namespace {
robot::Modeld plantModel(robot::Modeld model, const PlantConfig& config) {
  for (auto& inertia : model.inertias) {
    inertia.mass *= config.mass_scale;
    inertia.first_moment *= config.mass_scale;
    inertia.rotational *= config.mass_scale;
  }
  model.armature = Eigen::VectorXd::Constant(model.nv, config.armature);
  return model;
}
}  // namespace

SimulatedPanda::SimulatedPanda(const robot::Modeld& nominal, const PlantConfig& config,
                               const Eigen::VectorXd& q0)
    : plant_(plantModel(nominal, config)), data_(plant_), config_(config) {
  checkPlantArguments("SimulatedPanda", config, nominal, q0);
  if (config_.disturbance.size() == 0) config_.disturbance = Eigen::VectorXd::Zero(plant_.nv);
  q_ = q0, v_ = Eigen::VectorXd::Zero(plant_.nv), applied_ = Eigen::VectorXd::Zero(plant_.nv);
}

Eigen::VectorXd SimulatedPanda::acceleration(const Eigen::VectorXd& q, const Eigen::VectorXd& v,
                                             const Eigen::VectorXd& tau) {
  // Joint torque minus viscous damping and a smoothed Coulomb friction.
  const Eigen::VectorXd net = tau + config_.disturbance - config_.damping * v -
                              config_.coulomb_friction * (v.array() / 0.01).tanh().matrix();
  return robot::aba(plant_, data_, q, v, net);
}

void SimulatedPanda::step(const Eigen::VectorXd& tau) {
  require(tau.size() == plant_.nv && tau.allFinite(), "SimulatedPanda::step: tau must have ", plant_.nv,
          " finite entries");
  applied_ = tau.cwiseMax(-plant_.effort_limit).cwiseMin(plant_.effort_limit);
  const double h = config_.dt;
  const Eigen::VectorXd a1 = acceleration(q_, v_, applied_);
  const Eigen::VectorXd v1 = v_ + 0.5 * h * a1;
  const Eigen::VectorXd a2 = acceleration(q_ + 0.5 * h * v_, v1, applied_);
  const Eigen::VectorXd v2 = v_ + 0.5 * h * a2;
  const Eigen::VectorXd a3 = acceleration(q_ + 0.5 * h * v1, v2, applied_);
  const Eigen::VectorXd v3 = v_ + h * a3;
  const Eigen::VectorXd a4 = acceleration(q_ + h * v2, v3, applied_);
  q_ += h / 6.0 * (v_ + 2.0 * v1 + 2.0 * v2 + v3);
  v_ += h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4);
  // Joint limits: an inelastic stop.
  for (int i = 0; i < plant_.nq; ++i) {
    if (q_[i] < plant_.lower_position_limit[i])
      q_[i] = plant_.lower_position_limit[i], v_[i] = std::max(0.0, v_[i]);
    if (q_[i] > plant_.upper_position_limit[i])
      q_[i] = plant_.upper_position_limit[i], v_[i] = std::min(0.0, v_[i]);
  }
  time_ += h;
}

std::unique_ptr<Plant> makePlant(const robot::Modeld& nominal, const PlantConfig& config,
                                 const Eigen::VectorXd& q0, const PlantWorld& world) {
  if (config.engine == "own") return std::make_unique<SimulatedPanda>(nominal, config, q0);
  if (config.engine == "mujoco") return std::make_unique<MujocoPanda>(nominal, config, q0, world);
  throw InputError({"", -1, "plant.engine"},
                   "unknown plant engine '" + config.engine + "' (known: own, mujoco)");
}

PlantWorld plantWorld(const ServoScene& scene) {
  PlantWorld world;
  world.table_top = scene.tableTop();
  const Aabb box = meshBounds(*scene.mesh());
  world.object_center = (0.5 * (box.min + box.max)).cast<double>();
  world.object_half_extents = (0.5 * box.size()).cast<double>();
  world.X_BO0 = scene.X_BO0();
  return world;
}

Eigen::VectorXd SimulatedPanda::state() const {
  Eigen::VectorXd x(q_.size() + v_.size());
  x << q_, v_;
  return x;
}

// ---- Virtual-time loop -------------------------------------------------------------------------

Eigen::VectorXd pandaReadyPose() {
  Eigen::VectorXd q(7);
  q << 0, -0.785, 0, -2.356, 0, 1.571, 0.785;
  return q;
}

const std::map<std::string, double>& pandaLockedJoints() {
  static const std::map<std::string, double> fingers{{"panda_finger_joint1", 0.02},
                                                     {"panda_finger_joint2", 0.02}};
  return fingers;
}

robot::Modeld loadPanda() {
  robot::BuildOptions options;
  options.locked_joints = pandaLockedJoints();
  return robot::buildModelFromUrdf(dataPath("panda.urdf"), options);
}

ServoRunResult runServoVirtual(const robot::Modeld& model, const ServoRunConfig& config) {
  require(
      config.duration > 0 && config.camera_rate > 0 && config.camera_latency >= 0 &&
          config.controller.mpc_rate > 0,
      "ServoRunConfig: duration, camera_rate and controller.mpc_rate must be > 0 and camera_latency >= 0, "
      "got ",
      config.duration, ", ", config.camera_rate, ", ", config.controller.mpc_rate, " and ",
      config.camera_latency);
  const Eigen::VectorXd q0 = config.q0.size() ? config.q0 : pandaReadyPose();
  Eigen::VectorXd x_rest = Eigen::VectorXd::Zero(2 * model.nv);
  x_rest.head(model.nq) = q0;
  control::ServoProblem servo(model, config.controller.ocp, x_rest);
  control::MpcController mpc(servo, {}, config.controller.mpc_iterations);
  // Perception: the hand camera's frames, tracked by OLT over the scene's localizer.
  ServoScene scene(model, config.controller.ocp.camera_frame, q0, config.scene);
  const std::unique_ptr<Plant> plant_ptr = makePlant(model, config.plant, q0, plantWorld(scene));
  Plant& plant = *plant_ptr;
  TorqueLaw law(servo.model(), config.controller, q0);
  robot::Datad data(servo.model());
  auto cameraPose = [&](const Eigen::VectorXd& q) {
    robot::forwardKinematics(servo.model(), data, q);
    return robot::updateFramePlacement(servo.model(), data, servo.cameraFrame());
  };
  // The desired view is the starting one, or after the step that view orbited about the object
  // around the camera's vertical axis.
  const SE3d& X_OC_start = scene.X_OC0();
  const Eigen::Vector3d axis_O = X_OC_start.rotationMatrix() * Eigen::Vector3d::UnitY();
  const SE3d X_OC_step =
      SE3d(SO3d::exp(axis_O * (config.target_step_deg * M_PI / 180.0)), Eigen::Vector3d::Zero()) * X_OC_start;
  std::map<std::uint64_t, std::shared_ptr<const RgbdFrame>>
      recent;  // frames a PPF localizer may be asked about
  std::unique_ptr<OltVirtual<Tracker>> olt;
  if (config.scene.perception) {
    const PinholeCamerad camera = scene.camera();
    olt = std::make_unique<OltVirtual<Tracker>>(
        [&](std::uint64_t k) {
          const auto it = recent.find(k);
          return scene.answer(k, it == recent.end() ? nullptr : it->second.get());
        },
        [camera] { return Tracker(camera); }, scene.viewModels(), config.olt,
        VirtualTimeCosts{config.scene.localizer_latency, 0.003, 0.001});
  }
  ServoTarget target(config.target, X_OC_start);
  bool estimate_lost = true;
  struct PendingEstimate {
    double available, t_capture;
    SE3d X_BO;
    bool no_pose, lost;
  };
  std::deque<PendingEstimate> pending;
  double next_frame = 0.0, estimate_error = std::nan("");
  std::uint64_t frame_index = 0;
  RenderImages images;
  ServoRunResult result;
  const int steps = int(std::lround(config.duration / config.plant.dt));
  const int mpc_every = std::max(1, int(std::lround(1.0 / (config.controller.mpc_rate * config.plant.dt))));
  const int sample_every = std::max(1, int(std::lround(0.01 / config.plant.dt)));
  control::RiccatiCommand<double> command;
  bool have_command = false;
  Eigen::VectorXd tau(model.nv);
  TorqueLaw::Mode law_mode = TorqueLaw::Mode::startup;
  double last_above = -1.0;
  const double step_angle = std::abs(config.target_step_deg) * M_PI / 180.0;
  for (int k = 0; k <= steps; ++k) {
    const double t = k * config.plant.dt;
    const Eigen::VectorXd x = plant.state();
    const SE3d X_BO = scene.objectPose(t);
    const SE3d& X_OC_desired = t >= config.target_step_time ? X_OC_step : X_OC_start;
    const SE3d X_BC_ref = X_BO * X_OC_desired;
    if (config.scene.perception && t >= next_frame - 1e-9) {
      next_frame += 1.0 / config.camera_rate;
      const SE3d X_BC = cameraPose(x.head(model.nq));
      scene.render(t, X_BC, frame_index + 1, false, 0.0, images);
      auto rgbd = std::make_shared<const RgbdFrame>(RgbdFrame{t, images.color, images.depth});
      recent[frame_index] = rgbd;
      while (recent.size() > 64) recent.erase(recent.begin());
      scene.observe(frame_index++, t, X_BC.inverse() * X_BO);
      const OltOutput& out = olt->processFrame(rgbd);
      ++result.frames;
      PendingEstimate estimate{t + config.camera_latency, t, SE3d(), out.poses.empty(), true};
      if (!out.poses.empty()) {
        const OltPose& pose = out.poses.front();
        estimate.X_BO = X_BC * pose.X_CO, estimate.lost = pose.lost;
        estimate_error = (estimate.X_BO.translation() - X_BO.translation()).norm();
      }
      result.lost_frames += estimate.no_pose || estimate.lost;
      pending.push_back(estimate);
    }
    // The estimates reach the controller `camera_latency` after their capture.
    for (; !pending.empty() && pending.front().available <= t + 1e-9; pending.pop_front()) {
      const PendingEstimate& e = pending.front();
      estimate_lost = e.no_pose || e.lost;
      if (!e.no_pose) result.gate_held += target.observe(e.t_capture, e.X_BO, e.lost);
    }
    const bool stalled = t >= config.mpc_stall_from && t < config.mpc_stall_to;
    const bool lost = (t >= config.track_lost_from && t < config.track_lost_to) ||
                      (config.scene.perception && estimate_lost);
    if (k % mpc_every == 0 && !config.scene.perception) target.observe(t, X_BO);  // known: exact
    if (k % mpc_every == 0 && !stalled && !lost && target.ready()) {
      target.setDesiredView(X_OC_desired);
      const control::CameraReference& reference =
          target.reference(t, servo.problem().T(), config.controller.ocp.dt, cameraPose(x.head(model.nq)),
                           law_mode == TorqueLaw::Mode::safe_hold);
      const control::MpcStatus status = mpc.step(Timestamp::fromSeconds(t), x, reference);
      ++result.mpc_steps;
      if (status == control::MpcStatus::ok)
        command = mpc.command(), have_command = true;
      else
        ++result.mpc_failures;
    }
    const TorqueLaw::Mode mode = law.evaluate(t, x, have_command ? &command : nullptr, lost, tau);
    law_mode = mode;
    const double ratio = (tau.cwiseAbs().array() / servo.model().effort_limit.array()).maxCoeff();
    result.max_torque_ratio = std::max(result.max_torque_ratio, ratio);
    const SE3d error = X_BC_ref.inverse() * cameraPose(x.head(model.nq));
    const double rotation_error = error.rotation().log().norm(), position_error = error.translation().norm();
    if (t >= config.target_step_time && step_angle > 0 && rotation_error > 0.05 * step_angle) last_above = t;
    if (k % sample_every == 0)
      result.samples.push_back(
          {t, position_error, rotation_error, estimate_error, ratio, mode, x.head(model.nq), tau});
    result.final_position_error = position_error, result.final_rotation_error = rotation_error;
    if (k < steps) plant.moveObject(scene.objectPose(t)), plant.step(tau);
  }
  result.watchdog_trips = law.watchdogTrips();
  result.contact_periods = plant.contactPeriods();
  std::vector<double> second_half;
  for (const ServoSample& sample : result.samples)
    if (sample.t >= 0.5 * config.duration) second_half.push_back(sample.position_error);
  result.position_error_median = quantile(second_half, 0.5);
  result.position_error_p90 = quantile(second_half, 0.9);
  result.torque_rate_rms = torqueRateRms(result.samples);  // of the 100 Hz samples, as summarizeServoRun
  if (step_angle > 0 && last_above < config.duration - 0.2)
    result.settling_time = std::max(0.0, last_above - config.target_step_time);
  return result;
}

void writeVirtualServoLog(const std::string& dir, const ServoRunConfig& config, const ServoRunResult& r) {
  createFolder(dir);
  std::ostringstream csv;
  csv.precision(9);
  csv << "t,position_error_m,rotation_error_rad,estimate_error_m,max_torque_ratio,mode\n";
  for (const auto& s : r.samples)
    csv << s.t << ',' << s.position_error << ',' << s.rotation_error << ',' << s.estimate_error << ','
        << s.max_torque_ratio << ',' << int(s.mode) << '\n';
  writeFileAtomically((std::filesystem::path(dir) / "virtual_log.csv").string(), csv.str());
  std::vector<double> estimate;
  for (const auto& s : r.samples) estimate.push_back(1000 * s.estimate_error);
  const nlohmann::json j = {
      {"step_deg", config.target_step_deg},
      {"w_v", config.controller.ocp.placement_weight},
      {"settling_time_s", r.settling_time},
      {"final_position_error_m", r.final_position_error},
      {"final_rotation_error_deg", r.final_rotation_error * 180 / M_PI},
      {"camera_error_mm_second_half",
       {{"median", 1000 * r.position_error_median}, {"p90", 1000 * r.position_error_p90}}},
      {"max_torque_ratio", r.max_torque_ratio},
      {"torque_rate_rms_Nm_per_s", r.torque_rate_rms},
      {"watchdog_trips", r.watchdog_trips},
      {"arm_contact_periods", r.contact_periods},
      {"perception", config.scene.perception},
      {"camera_latency_s", config.camera_latency},
      {"motion", config.scene.object.motion},
      {"sim", config.plant.engine},
      {"frames", r.frames},
      {"lost_frames", r.lost_frames},
      {"rejected_estimate_jumps", r.gate_held},
      {"estimate_error_mm", {{"median", quantile(estimate, 0.5)}, {"p90", quantile(estimate, 0.9)}}}};
  writeFileAtomically((std::filesystem::path(dir) / "virtual_summary.json").string(), j.dump(2) + "\n");
}

}  // namespace poseservo
