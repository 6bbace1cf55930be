#include "poseservo/sim/simulated_robot.hpp"

#include <chrono>
#include <thread>
#include <utility>

#include "poseservo/core/thread_scheduling.hpp"

namespace poseservo {

SimulatedRobot::SimulatedRobot(const robot::Modeld& nominal, const PlantConfig& config,
                               const Eigen::VectorXd& q0, const PlantWorld& world,
                               std::function<SE3d(double)> object_motion)
    : config_(config),
      plant_(makePlant(nominal, config, q0, world)),
      object_motion_(std::move(object_motion)) {
  const Eigen::VectorXd x = plant_->state();
  truth_.write(RobotState{0.0, x.head(dof()), x.tail(dof()), 0});
}

void SimulatedRobot::control(const ControlCallback& callback) {
  using SteadyClock = std::chrono::steady_clock;
  // Best effort: a real-time priority, as a robot driver's control thread has (needs the
  // privilege; without it the thread runs at normal priority and the lateness figures say so).
  realtime_priority_ = setRealtimePriority(80);
  const int n = dof();
  const auto period = std::chrono::duration<double>(config_.dt);
  RobotState state{0.0, Eigen::VectorXd::Zero(n), Eigen::VectorXd::Zero(n), 0};
  Eigen::VectorXd tau = Eigen::VectorXd::Zero(n), x(2 * n);
  lateness_us_.clear();
  lateness_us_.reserve(1 << 20);
  const auto start = SteadyClock::now();
  for (std::int64_t k = 0; !stop_.load(std::memory_order_relaxed); ++k) {
    const auto due = start + std::chrono::duration_cast<SteadyClock::duration>(period * double(k));
    std::this_thread::sleep_until(due);
    const double late = std::chrono::duration<double>(SteadyClock::now() - due).count();
    if (lateness_us_.size() < lateness_us_.capacity()) lateness_us_.push_back(1e6 * late);
    if (late > config_.dt) ++state.missed_deadlines;
    x = plant_->state();
    state.time = double(k) * config_.dt;  // the robot's clock
    state.q = x.head(n), state.dq = x.tail(n);
    if (!callback(state, tau)) break;
    if (object_motion_) plant_->moveObject(object_motion_(state.time));
    plant_->step(tau);
    x = plant_->state();
    truth_.writeWith([&](RobotState& s) {
      s.time = state.time + config_.dt, s.q = x.head(n), s.dq = x.tail(n);
      s.missed_deadlines = state.missed_deadlines;
    });
  }
}

}  // namespace poseservo
