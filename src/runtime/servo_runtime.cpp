#include "poseservo/runtime/servo_runtime.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>

#include "poseservo/core/config.hpp"
#include "poseservo/core/error.hpp"
#include "poseservo/core/thread_scheduling.hpp"
#include "poseservo/robot/kinematics.hpp"

namespace poseservo {

namespace {
using WallClock = std::chrono::steady_clock;
double secondsSince(WallClock::time_point t0) {
  return std::chrono::duration<double>(WallClock::now() - t0).count();
}
}  // namespace

void readConfig(ConfigMap& map, ServoRuntimeConfig& c) {
  map.field("controller", c.controller)
      .field("target", c.target)
      .field("olt", c.olt)
      .field("target_object", c.target_object, Range::closed(1, 2147483647))
      .field("duration", c.duration, Range::atLeast(0))
      .field("estimate_timeout", c.estimate_timeout, Range::positive(3600))
      .field("perception", c.perception)
      .field("stop_when_camera_ends", c.stop_when_camera_ends)
      .field("frame_queue", c.frame_queue, Range::closed(1, 1024))
      .field("log_rate", c.log_rate, Range::positive(100000))
      .field("max_log_seconds", c.max_log_seconds, Range::closed(0, 86400))
      .field("mpc_priority", c.mpc_priority, Range::closed(0, 98))
      .field("control_cpus", c.control_cpus)
      .field("perception_cpus", c.perception_cpus);
}

ServoRuntime::ServoRuntime(const robot::Modeld& model, const Eigen::VectorXd& q_rest,
                           const SE3d& X_OC_desired, RobotInterface& robot, CameraSource& camera,
                           Localizer& localizer, ViewModelLookup view_models, ServoRuntimeConfig config)
    : config_(config),
      robot_(robot),
      camera_(camera),
      servo_(model, config.controller.ocp,
             (Eigen::VectorXd(2 * model.nv) << q_rest, Eigen::VectorXd::Zero(model.nv)).finished()),
      X_OC_desired_(X_OC_desired),
      q_rest_(q_rest),
      law_(servo_.model(), config.controller, q_rest),
      state_history_(1024, OverflowPolicy::overwrite_oldest),
      frames_(std::size_t(std::max(1, config.frame_queue)), OverflowPolicy::overwrite_oldest) {
  require(q_rest.size() == model.nq && model.nq == model.nv, "ServoRuntime: q_rest must have ", model.nq,
          " entries (got ", q_rest.size(), ")");
  require(robot.dof() == model.nv, "ServoRuntime: the robot has ", robot.dof(), " joints, the model ",
          model.nv);
  require(model.nq <= JointSample::kMaxDof, "ServoRuntime: at most ", int(JointSample::kMaxDof), " joints");
  require(robot.period() > 0 && robot.period() < 1.0, "ServoRuntime: robot period must be in (0, 1) s, got ",
          robot.period());
  require(config.controller.mpc_rate > 0 && config.log_rate > 0 && config.duration >= 0 &&
              config.estimate_timeout > 0 && config.max_log_seconds >= 0,
          "ServoRuntimeConfig: mpc_rate, log_rate and estimate_timeout must be > 0, duration and "
          "max_log_seconds >= 0");
  require(X_OC_desired.translation().allFinite(), "ServoRuntime: X_OC_desired is not finite");
  const double period = robot.period();
  log_every_ = std::max<std::size_t>(1, std::size_t(std::lround(1.0 / (config.log_rate * period))));
  const std::size_t log_capacity = std::size_t(config.max_log_seconds / period) + 1;
  const int n = model.nv;
  result_.control.resize(log_capacity / log_every_ + 1,
                         ControlSample{0, Eigen::VectorXd::Zero(n), Eigen::VectorXd::Zero(n),
                                       Eigen::VectorXd::Zero(n), TorqueLaw::Mode::startup, 0});
  result_.callback_seconds.resize(log_capacity, 0.0f);
  x_ = Eigen::VectorXd::Zero(2 * n);
  RobotState initial{0.0, q_rest, Eigen::VectorXd::Zero(n), 0};
  state_to_mpc_.write(initial);
  if (config.perception) {
    const PinholeCamerad pinhole(camera.intrinsics());
    olt_ = std::make_unique<OltScheduler<Localizer, Tracker>>(
        localizer, [pinhole] { return Tracker(pinhole); }, std::move(view_models), config.olt);
  }
}

ServoRuntime::~ServoRuntime() {
  if (started_) {
    stop();
    try {
      wait();
    } catch (...) {
    }
  }
}

void ServoRuntime::setFrameObserver(FrameObserver observer) { observer_ = std::move(observer); }
void ServoRuntime::setBeforeTracking(FrameHook hook) { before_tracking_ = std::move(hook); }
void ServoRuntime::setKnownObjectPose(std::function<SE3d(double)> X_BO) { known_X_BO_ = std::move(X_BO); }

void ServoRuntime::guarded(const char* thread, const std::function<void()>& body) {
  try {
    body();
  } catch (const std::exception& e) {
    {
      std::lock_guard<std::mutex> lock(error_mutex_);
      if (error_.empty()) error_ = std::string(thread) + " thread: " + e.what();
    }
    endRun();
  }
}

void ServoRuntime::start() {
  require(!started_, "ServoRuntime::start: already started (a runtime runs once)");
  require(config_.perception || known_X_BO_,
          "ServoRuntime: without perception, setKnownObjectPose is needed");
  started_ = true;
  running_.store(true);
  auto pin = [this](const std::vector<int>& cpus) {
    if (!pinCurrentThread(cpus)) pinned_.store(false);
  };
  // OLT's worker starts on the perception thread, so that it inherits its CPUs.
  perception_thread_ = std::thread([this, pin] {
    guarded("perception", [this, pin] {
      pin(config_.perception_cpus);
      if (olt_) olt_->start();
      perceptionLoop();
    });
  });
  camera_thread_ = std::thread([this, pin] {
    guarded("camera", [this, pin] {
      pin(config_.perception_cpus);
      cameraLoop();
    });
  });
  mpc_thread_ = std::thread([this, pin] {
    guarded("MPC", [this, pin] {
      pin(config_.control_cpus);
      if (config_.mpc_priority > 0) result_.mpc_realtime = setRealtimePriority(config_.mpc_priority);
      mpcLoop();
    });
  });
  robot_thread_ = std::thread([this, pin] {
    pin(config_.control_cpus);
    guarded("robot", [this] {
      robot_.control(
          [this](const RobotState& state, Eigen::VectorXd& tau) { return controlTick(state, tau); });
    });
    robot_done_.store(true);
    running_.store(false);
    camera_.stop();
  });
}

void ServoRuntime::stop() {
  stop_requested_.store(true);
  endRun();
}

void ServoRuntime::endRun() {
  running_.store(false);
  robot_.stop();
  camera_.stop();
}

// ---- Robot thread: the driver's period callback ------------------------------------------------

bool ServoRuntime::controlTick(const RobotState& state, Eigen::VectorXd& tau) {
  const auto t0 = WallClock::now();
  const long k = result_.ticks++;
  const int n = int(q_rest_.size());
  if (state.q.size() != n || state.dq.size() != n) throw InvalidArgument("robot state has the wrong size");
  x_.head(n) = state.q, x_.tail(n) = state.dq;
  robot_time_.store(state.time, std::memory_order_relaxed);
  result_.missed_deadlines = state.missed_deadlines;
  // The watchdog's view of perception: lost, none yet, or too old on the robot's clock.
  bool lost = false;
  if (config_.perception) {
    const double estimate_t = estimate_time_.load(std::memory_order_acquire);
    const bool stale = estimate_t >= 0 && state.time - estimate_t > config_.estimate_timeout;
    result_.stale_estimate_ticks += stale;
    lost = track_lost_.load(std::memory_order_acquire) || stale;
  }
  command_.refresh();
  const control::RiccatiCommand<double>* command = command_.hasValue() ? &command_.current() : nullptr;
  const TorqueLaw::Mode mode = law_.evaluate(state.time, x_, command, lost, tau);
  result_.safe_hold_ticks += mode == TorqueLaw::Mode::safe_hold;
  safe_hold_.store(mode == TorqueLaw::Mode::safe_hold, std::memory_order_relaxed);
  const double ratio = (tau.cwiseAbs().array() / servo_.model().effort_limit.array()).maxCoeff();
  result_.max_torque_ratio = std::max(result_.max_torque_ratio, ratio);
  if (std::size_t(k) % log_every_ == 0 && std::size_t(k) / log_every_ < result_.control.size()) {
    ControlSample& s = result_.control[std::size_t(k) / log_every_];
    s.t = state.time, s.q = state.q, s.dq = state.dq, s.tau = tau, s.mode = mode, s.max_torque_ratio = ratio;
  }
  state_to_mpc_.writeWith([&](RobotState& s) {
    s.time = state.time, s.missed_deadlines = state.missed_deadlines;
    s.q = state.q, s.dq = state.dq;
  });
  JointSample history;
  history.t = state.time;
  for (int i = 0; i < n; ++i) history.q[std::size_t(i)] = state.q[i];
  state_history_.push(history);
  result_.duration = state.time;
  if (std::size_t(k) < result_.callback_seconds.size())
    result_.callback_seconds[std::size_t(k)] = float(secondsSince(t0));
  if (!running_.load(std::memory_order_relaxed)) return false;
  return config_.duration <= 0 || state.time + 0.5 * robot_.period() < config_.duration;
}

// ---- MPC thread --------------------------------------------------------------------------------

void ServoRuntime::mpcLoop() {
  control::MpcController mpc(servo_, {}, config_.controller.mpc_iterations);
  ServoTarget target(config_.target, X_OC_desired_);
  robot::Datad data(servo_.model());
  const auto start = WallClock::now();
  const double period = 1.0 / config_.controller.mpc_rate;
  double last_state_time = -1, last_estimate_time = -1;
  for (std::size_t k = 0; running_.load(); ++k) {
    std::this_thread::sleep_until(start + std::chrono::duration<double>(double(k) * period));
    const RobotState& s = state_to_mpc_.latest();
    if (s.time == last_state_time && k > 0) continue;  // the robot has not moved on (a stalled driver)
    last_state_time = s.time;
    if (config_.perception) {
      const ObjectEstimate& object = estimate_.latest();
      if (object.t < 0 || object.lost || s.time - object.t > config_.estimate_timeout) {
        ++result_.mpc_waiting;
        if (object.lost) target.observe(object.t, object.X_BO, true);
        continue;
      }
      if (object.t > last_estimate_time) {  // each estimate once (the MPC runs faster than the camera)
        last_estimate_time = object.t;
        result_.gate_held += target.observe(object.t, object.X_BO);
      }
      if (!target.ready()) {
        ++result_.mpc_waiting;
        continue;
      }
    } else {
      target.observe(s.time, known_X_BO_(s.time));
    }
    Eigen::VectorXd x(s.q.size() + s.dq.size());
    x << s.q, s.dq;
    robot::forwardKinematics(servo_.model(), data, s.q);
    const SE3d X_BC = robot::updateFramePlacement(servo_.model(), data, servo_.cameraFrame());
    const auto t0 = WallClock::now();
    const control::CameraReference& reference =
        target.reference(s.time, servo_.problem().T(), config_.controller.ocp.dt, X_BC,
                         safe_hold_.load(std::memory_order_relaxed));
    const control::MpcStatus status = mpc.step(Timestamp::fromSeconds(s.time), x, reference);
    ++result_.mpc_steps;
    if (status == control::MpcStatus::ok)
      command_.write(mpc.command());
    else
      ++result_.mpc_failures;
    mpc_seconds_.push_back(secondsSince(t0));
  }
}

// ---- Camera thread -----------------------------------------------------------------------------

void ServoRuntime::cameraLoop() {
  double last_stamp = -1e300;
  while (running_.load()) {
    auto frame = std::make_shared<CameraFrame>();
    if (!camera_.next(*frame)) break;
    require(frame->rgbd != nullptr, "the camera delivered a frame without images");
    camera_frames_.fetch_add(1, std::memory_order_relaxed);
    // Checked here, where every frame passes: the perception thread takes only the newest and
    // would miss a stale one that a newer frame followed. Never track backwards in time.
    if (!(frame->rgbd->time > last_stamp)) {
      out_of_order_.fetch_add(1, std::memory_order_relaxed);
      continue;
    }
    last_stamp = frame->rgbd->time;
    frames_.push(std::move(frame));
  }
  if (config_.stop_when_camera_ends) endRun();
}

// ---- Perception thread -------------------------------------------------------------------------

bool ServoRuntime::cameraPoseAt(double t, const std::vector<JointSample>& history, robot::Datad& data,
                                SE3d& X_BC) const {
  if (history.empty()) return false;
  // The two samples around t, linearly interpolated (the newest one when t is past it).
  auto after = std::lower_bound(history.begin(), history.end(), t,
                                [](const JointSample& s, double time) { return s.t < time; });
  const int n = int(q_rest_.size());
  Eigen::VectorXd q(n);
  if (after == history.end()) after = history.end() - 1;
  if (after == history.begin() || after->t <= t) {
    for (int i = 0; i < n; ++i) q[i] = after->q[std::size_t(i)];
  } else {
    const JointSample& b = *after;
    const JointSample& a = *(after - 1);
    const double w = (t - a.t) / std::max(1e-12, b.t - a.t);
    for (int i = 0; i < n; ++i) q[i] = (1 - w) * a.q[std::size_t(i)] + w * b.q[std::size_t(i)];
  }
  robot::forwardKinematics(servo_.model(), data, q);
  X_BC = robot::updateFramePlacement(servo_.model(), data, servo_.cameraFrame());
  return true;
}

void ServoRuntime::processFrame(const CameraFrame& frame, std::vector<JointSample>& history,
                                robot::Datad& data) {
  PerceptionSample ps;
  ps.t_capture = frame.rgbd->time;
  if (!cameraPoseAt(ps.t_capture, history, data, ps.X_BC)) return;  // no robot state yet
  for (const Detection& d : frame.ground_truth)
    if (d.obj_id == config_.target_object) ps.has_truth = true, ps.X_CO_true = d.X_CO;
  ObjectEstimate estimate;
  estimate.t = ps.t_capture;
  OltOutput none;
  const OltOutput* out = &none;
  if (olt_) {
    if (before_tracking_) before_tracking_(tracked_frames_, frame);
    ++tracked_frames_;
    const auto t0 = WallClock::now();
    out = &olt_->processFrame(frame.rgbd);
    ps.processing = secondsSince(t0);
    for (const OltPose& p : out->poses) {
      if (p.obj_id != config_.target_object) continue;
      estimate.X_BO = ps.X_BC * p.X_CO, estimate.lost = p.lost;
      ps.X_CO = p.X_CO, ps.quality = p.quality, ps.source = int(p.source), ps.lost = p.lost;
      break;
    }
    estimate_.write(estimate);
    track_lost_.store(estimate.lost, std::memory_order_release);
    estimate_time_.store(estimate.t, std::memory_order_release);
  }
  ps.latency = robot_time_.load(std::memory_order_relaxed) - ps.t_capture;
  perception_log_.push_back(ps);
  if (observer_) observer_(frame, *out, ps.X_BC);
}

void ServoRuntime::perceptionLoop() {
  robot::Datad data(servo_.model());
  std::vector<JointSample> history;  // ~1 s of robot states, oldest first
  const double keep = std::max(1.0, 2 * config_.estimate_timeout);
  while (running_.load()) {
    for (JointSample s; state_history_.pop(s);) history.push_back(s);
    if (!history.empty()) {
      const double oldest = history.back().t - keep;
      const auto first =
          std::find_if(history.begin(), history.end(), [&](const JointSample& s) { return s.t >= oldest; });
      history.erase(history.begin(), first);
    }
    std::shared_ptr<const CameraFrame> frame;
    if (!frames_.popLatest(frame)) {
      std::this_thread::sleep_for(std::chrono::microseconds(300));
      continue;
    }
    processFrame(*frame, history, data);
  }
}

// ---- Join --------------------------------------------------------------------------------------

ServoRuntimeResult ServoRuntime::wait() {
  require(started_, "ServoRuntime::wait: not started");
  if (robot_thread_.joinable()) robot_thread_.join();
  running_.store(false);
  camera_.stop();
  if (mpc_thread_.joinable()) mpc_thread_.join();
  if (camera_thread_.joinable()) camera_thread_.join();
  if (perception_thread_.joinable()) perception_thread_.join();
  if (olt_) {
    olt_->stop();
    result_.olt = olt_->stats();
  }
  ServoRuntimeResult r = std::move(result_);
  result_ = {};
  const std::size_t logged =
      std::min<std::size_t>(r.control.size(), (std::size_t(r.ticks) + log_every_ - 1) / log_every_);
  r.control.resize(logged);
  r.callback_seconds.resize(std::min<std::size_t>(r.callback_seconds.size(), std::size_t(r.ticks)));
  r.mpc_seconds = std::move(mpc_seconds_);
  r.pinned = pinned_.load() && !(config_.control_cpus.empty() && config_.perception_cpus.empty());
  r.perception = std::move(perception_log_);
  r.watchdog_trips = law_.watchdogTrips();
  r.camera_frames = camera_frames_.load();
  r.frames_out_of_order = out_of_order_.load();
  r.frames_dropped = long(frames_.droppedCount());
  r.stopped = stop_requested_.load();
  {
    std::lock_guard<std::mutex> lock(error_mutex_);
    r.error = error_;
  }
  return r;
}

}  // namespace poseservo
