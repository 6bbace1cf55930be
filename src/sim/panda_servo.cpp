#include "poseservo/sim/panda_servo.hpp"

#include <algorithm>
#include <cmath>
#include <map>
#include <memory>

#include "poseservo/core/config.hpp"
#include "poseservo/core/error.hpp"
#include "poseservo/geometry/primitives.hpp"
#include "poseservo/perception/olt.hpp"
#include "poseservo/perception/ppf_localizer.hpp"
#include "poseservo/render/renderer.hpp"
#include "poseservo/render/sensor.hpp"
#include "poseservo/robot/dynamics.hpp"
#include "poseservo/robot/kinematics.hpp"

namespace poseservo {

void readConfig(ConfigMap& map, PlantConfig& c) {
  map.field("mass_scale", c.mass_scale)
      .field("damping", c.damping)
      .field("coulomb_friction", c.coulomb_friction)
      .field("dt", c.dt);
}

void readConfig(ConfigMap& map, ObjectMotionConfig& c) {
  map.field("motion", c.motion).field("amplitude", c.amplitude).field("period", c.period);
}

void readConfig(ConfigMap& map, ServoControllerConfig& c) {
  map.field("ocp", c.ocp)
      .field("mpc_iterations", c.mpc_iterations)
      .field("mpc_rate", c.mpc_rate)
      .field("watchdog_timeout", c.watchdog_timeout)
      .field("hold_damping", c.hold_damping)
      .field("hold_stiffness", c.hold_stiffness)
      .field("startup_blend", c.startup_blend);
}

// ---- SimulatedPanda ----------------------------------------------------------------------------

namespace {
robot::Modeld scaledPlant(robot::Modeld model, double mass_scale) {
  for (auto& inertia : model.inertias) {
    inertia.mass *= mass_scale;
    inertia.first_moment *= mass_scale;
    inertia.rotational *= mass_scale;
  }
  return model;
}
}  // namespace

SimulatedPanda::SimulatedPanda(const robot::Modeld& nominal, const PlantConfig& config,
                               const Eigen::VectorXd& q0)
    : plant_(scaledPlant(nominal, config.mass_scale)), data_(plant_), config_(config) {
  require(config.mass_scale > 0 && config.damping >= 0 && config.coulomb_friction >= 0 && config.dt > 0,
          "PlantConfig: mass_scale > 0, damping >= 0, coulomb_friction >= 0 and dt > 0 are required");
  require(q0.size() == plant_.nq && q0.allFinite(), "SimulatedPanda: q0 must have ", plant_.nq,
          " finite entries");
  q_ = q0, v_ = Eigen::VectorXd::Zero(plant_.nv), applied_ = Eigen::VectorXd::Zero(plant_.nv);
}

Eigen::VectorXd SimulatedPanda::acceleration(const Eigen::VectorXd& q, const Eigen::VectorXd& v,
                                             const Eigen::VectorXd& tau) {
  // Joint torque minus viscous damping and a smoothed Coulomb friction.
  const Eigen::VectorXd net =
      tau - config_.damping * v - config_.coulomb_friction * (v.array() / 0.01).tanh().matrix();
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

Eigen::VectorXd SimulatedPanda::state() const {
  Eigen::VectorXd x(q_.size() + v_.size());
  x << q_, v_;
  return x;
}

// ---- Object motion -----------------------------------------------------------------------------

SE3d objectPose(const ObjectMotionConfig& c, const SE3d& X_BO_start, double t) {
  const double w = 2.0 * M_PI / std::max(1e-6, c.period);
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();
  double yaw = 0.0;
  if (c.motion == "still") {
  } else if (c.motion == "drift" || c.motion == "handheld") {
    offset = c.amplitude * Eigen::Vector3d(std::sin(w * t), 1.0 - std::cos(w * t), 0.0);
    yaw = 0.2 * std::sin(w * t);
    if (c.motion == "handheld")  // tremor: a few millimetres at 2-5 Hz
      offset += 0.003 * Eigen::Vector3d(std::sin(2 * M_PI * 2.3 * t), std::sin(2 * M_PI * 3.1 * t + 1.0),
                                        std::sin(2 * M_PI * 4.7 * t + 2.0));
  } else if (c.motion == "steps") {
    const int k = int(std::floor(t / c.period));
    offset = c.amplitude * Eigen::Vector3d(k % 2, (k / 2) % 2, 0.0);
  } else {
    throw InvalidArgument("ObjectMotionConfig.motion must be still, drift, handheld or steps, got '" +
                          c.motion + "'");
  }
  return SE3d::fromTranslation(offset) * X_BO_start * SE3d(SO3d::rotZ(yaw), Eigen::Vector3d::Zero());
}

// ---- TorqueLaw ---------------------------------------------------------------------------------

TorqueLaw::TorqueLaw(const robot::Modeld& model, const ServoControllerConfig& config,
                     const Eigen::VectorXd& q_hold)
    : model_(model),
      data_(model),
      config_(config),
      feedback_(model.effort_limit, fromSeconds(config.watchdog_timeout)),
      q_hold_(q_hold),
      hold_(model.nv),
      mpc_tau_(model.nv) {}

TorqueLaw::Mode TorqueLaw::evaluate(double t, const Eigen::VectorXd& x,
                                    const control::RiccatiCommand<double>* command, bool track_lost,
                                    Eigen::VectorXd& tau) {
  const int n = model_.nv;
  if (!x.allFinite()) {  // nothing sensible to do but hold the last torque
    tau = feedback_.lastGood();
    if (tau.size() != n) tau = Eigen::VectorXd::Zero(n);
    return last_ = Mode::safe_hold;
  }
  const auto q = x.head(n), v = x.tail(n);
  const Eigen::VectorXd& g = robot::computeGeneralizedGravity(model_, data_, q);
  Mode mode = Mode::safe_hold;
  bool have_command = false;
  if (command && command->valid() && !track_lost) {
    feedback_.setHoldTorque(g);
    const control::FeedbackStatus status =
        feedback_.evaluate(*command, x, Timestamp::fromSeconds(t), mpc_tau_);
    have_command = status == control::FeedbackStatus::ok || status == control::FeedbackStatus::saturated;
  }
  if (have_command) {
    if (first_command_ < 0) first_command_ = t;
    const double alpha =
        config_.startup_blend > 0 ? std::clamp((t - first_command_) / config_.startup_blend, 0.0, 1.0) : 1.0;
    hold_ = g + config_.hold_stiffness * (q_hold_ - q) - 2.0 * std::sqrt(config_.hold_stiffness) * v;
    tau = (1.0 - alpha) * hold_ + alpha * mpc_tau_;
    mode = alpha < 1.0 ? Mode::startup : Mode::mpc;
  } else if (first_command_ < 0) {
    tau = g + config_.hold_stiffness * (q_hold_ - q) - 2.0 * std::sqrt(config_.hold_stiffness) * v;
    mode = Mode::startup;  // waiting for the first solution: hold the joints
  } else {
    tau = g - config_.hold_damping * v;  // the watchdog's safe hold
    mode = Mode::safe_hold;
  }
  if (mode == Mode::safe_hold && last_ != Mode::safe_hold) ++trips_;
  tau = tau.cwiseMax(-model_.effort_limit).cwiseMin(model_.effort_limit);
  return last_ = mode;
}

// ---- Virtual-time loop -------------------------------------------------------------------------

Eigen::VectorXd pandaReadyPose() {
  Eigen::VectorXd q(7);
  q << 0, -0.785, 0, -2.356, 0, 1.571, 0.785;
  return q;
}

ServoRunResult runServoVirtual(const robot::Modeld& model, const ServoRunConfig& config) {
  const Eigen::VectorXd q0 = config.q0.size() ? config.q0 : pandaReadyPose();
  Eigen::VectorXd x_rest = Eigen::VectorXd::Zero(2 * model.nv);
  x_rest.head(model.nq) = q0;
  control::ServoProblem servo(model, config.controller.ocp, x_rest);
  control::MpcController mpc(servo, {}, config.controller.mpc_iterations);
  SimulatedPanda plant(model, config.plant, q0);
  TorqueLaw law(servo.model(), config.controller, q0);
  robot::Datad data(servo.model());
  auto cameraPose = [&](const Eigen::VectorXd& q) {
    robot::forwardKinematics(servo.model(), data, q);
    return robot::updateFramePlacement(servo.model(), data, servo.cameraFrame());
  };
  // The object upright, straight ahead of the camera at start; the desired view is the starting
  // one, or after the step that view orbited about the object around the camera's vertical axis.
  const SE3d X_BC0 = cameraPose(q0);
  const SE3d X_BO0 = SE3d::fromTranslation(X_BC0 * Eigen::Vector3d(0, 0, config.object_distance));
  const SE3d X_OC_start = X_BO0.inverse() * X_BC0;
  const Eigen::Vector3d axis_O = X_OC_start.rotationMatrix() * Eigen::Vector3d::UnitY();
  const SE3d X_OC_step =
      SE3d(SO3d::exp(axis_O * (config.target_step_deg * M_PI / 180.0)), Eigen::Vector3d::Zero()) * X_OC_start;

  // Perception: the hand camera's frames, tracked by OLT with a replay localizer.
  std::shared_ptr<const TriangleMesh> mesh;
  std::shared_ptr<const ViewModel> view_model;
  std::unique_ptr<RenderScene> scene;
  std::unique_ptr<ReplayLocalizer> localizer;
  std::unique_ptr<PpfLocalizer> ppf;
  std::map<std::uint64_t, std::shared_ptr<const RgbdFrame>>
      recent;  // the frames the PPF localizer may be asked about
  std::unique_ptr<OltVirtual<Tracker>> olt;
  const PinholeCamerad camera(config.camera);
  const Renderer renderer;  // no shadows: the loop renders 30 frames a second
  int object_instance = -1;
  if (config.perception) {
    mesh = std::make_shared<const TriangleMesh>(loadObject(config.object_name));
    view_model = std::make_shared<const ViewModel>(
        config.view_model_cache.empty()
            ? ViewModel::build(*mesh, config.view_model)
            : ViewModel::loadOrBuild(*mesh, config.view_model, config.view_model_cache));
    scene = std::make_unique<RenderScene>();
    object_instance = scene->addInstance(scene->addMesh(mesh), X_BO0);
    BackgroundPlane table;
    table.offset = X_BO0.translation().z() + double(mesh->vertices.row(2).minCoeff());
    TextureConfig wood;
    wood.pattern = "wood", wood.seed = 3;
    table.material.texture = makeTexture(wood);
    scene->setBackgroundPlane(table);
    scene->commit();
    localizer = std::make_unique<ReplayLocalizer>(
        config.localizer_errors.empty()
            ? gaussianErrors(2.9 * M_PI / 180.0 / 1.54, 0.0071 / 1.54, 0.015, 20000, 1)
            : readKeyframeErrors(config.localizer_errors));
    require(config.localizer == "replay" || config.localizer == "ppf",
            "ServoRunConfig.localizer must be replay or ppf, got '", config.localizer, "'");
    if (config.localizer == "ppf") {
      ppf = std::make_unique<PpfLocalizer>(camera);
      ppf->addObject(
          1,
          std::make_shared<const PpfModel>(config.ppf_model_cache.empty()
                                               ? PpfModel::build(*mesh)
                                               : PpfModel::loadOrBuild(*mesh, {}, config.ppf_model_cache)),
          view_model);
    }
    auto localize = [&](std::uint64_t k) {
      if (!ppf) return localizer->answer(k);
      const auto it = recent.find(k);
      return it == recent.end() ? std::vector<Detection>{} : ppf->detect(*it->second);
    };
    olt = std::make_unique<OltVirtual<Tracker>>(
        localize, [&] { return Tracker(camera); }, [&](int) { return view_model; }, OltConfig{},
        VirtualTimeCosts{config.localizer_latency, 0.003, 0.001});
  }
  SE3d X_BO_estimate;
  bool have_estimate = false, estimate_lost = true;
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
  double last_above = -1.0;
  const double step_angle = std::abs(config.target_step_deg) * M_PI / 180.0;
  for (int k = 0; k <= steps; ++k) {
    const double t = k * config.plant.dt;
    const Eigen::VectorXd x = plant.state();
    const SE3d X_BO = objectPose(config.object, X_BO0, t);
    const SE3d& X_OC_desired = t >= config.target_step_time ? X_OC_step : X_OC_start;
    const SE3d X_BC_ref = X_BO * X_OC_desired;
    if (config.perception && t >= next_frame - 1e-9) {
      next_frame += 1.0 / config.camera_rate;
      const SE3d X_BC = cameraPose(x.head(model.nq));
      scene->setPose(object_instance, X_BO);
      scene->commit();
      renderer.render(*scene, camera, X_BC, {true, false, false, true}, images);
      applyColorSensor(images.color, ColorSensorConfig{}, frame_index + 1);
      applyDepthSensor(images.depth, cv::Mat(), camera, DepthSensorConfig{}, frame_index + 1);
      auto rgbd = std::make_shared<const RgbdFrame>(RgbdFrame{t, images.color, images.depth});
      if (ppf) {
        recent[frame_index] = rgbd;
        while (recent.size() > 64) recent.erase(recent.begin());
      }
      localizer->setGroundTruth(frame_index++, {{1, X_BC.inverse() * X_BO, 1.0}});
      const OltOutput& out = olt->processFrame(rgbd);
      ++result.frames;
      estimate_lost = out.poses.empty() || out.poses.front().lost;
      result.lost_frames += estimate_lost;
      if (!out.poses.empty()) {
        X_BO_estimate = X_BC * out.poses.front().X_CO, have_estimate = true;
        estimate_error = (X_BO_estimate.translation() - X_BO.translation()).norm();
      }
    }
    const bool stalled = t >= config.mpc_stall_from && t < config.mpc_stall_to;
    const bool lost =
        (t >= config.track_lost_from && t < config.track_lost_to) || (config.perception && estimate_lost);
    const bool can_servo = !config.perception || have_estimate;
    if (k % mpc_every == 0 && !stalled && !lost && can_servo) {
      const SE3d target = config.perception ? X_BO_estimate * X_OC_desired : X_BC_ref;
      const control::MpcStatus status = mpc.step(Timestamp::fromSeconds(t), x, target);
      ++result.mpc_steps;
      if (status == control::MpcStatus::ok)
        command = mpc.command(), have_command = true;
      else
        ++result.mpc_failures;
    }
    const TorqueLaw::Mode mode = law.evaluate(t, x, have_command ? &command : nullptr, lost, tau);
    const double ratio = (tau.cwiseAbs().array() / servo.model().effort_limit.array()).maxCoeff();
    result.max_torque_ratio = std::max(result.max_torque_ratio, ratio);
    const SE3d error = X_BC_ref.inverse() * cameraPose(x.head(model.nq));
    const double rotation_error = error.rotation().log().norm(), position_error = error.translation().norm();
    if (t >= config.target_step_time && step_angle > 0 && rotation_error > 0.05 * step_angle) last_above = t;
    if (k % sample_every == 0)
      result.samples.push_back(
          {t, position_error, rotation_error, estimate_error, ratio, mode, x.head(model.nq), tau});
    result.final_position_error = position_error, result.final_rotation_error = rotation_error;
    if (k < steps) plant.step(tau);
  }
  result.watchdog_trips = law.watchdogTrips();
  if (step_angle > 0 && last_above < config.duration - 0.2)
    result.settling_time = std::max(0.0, last_above - config.target_step_time);
  return result;
}

}  // namespace poseservo
