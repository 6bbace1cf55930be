#include "poseservo/runtime/torque_law.hpp"

#include <algorithm>
#include <cmath>

#include "poseservo/core/config.hpp"
#include "poseservo/robot/dynamics.hpp"

namespace poseservo {

void readConfig(ConfigMap& map, ServoControllerConfig& c) {
  map.field("ocp", c.ocp)
      .field("mpc_iterations", c.mpc_iterations, Range::closed(1, 1000))
      .field("mpc_rate", c.mpc_rate, Range::positive(10000))
      .field("watchdog_timeout", c.watchdog_timeout, Range::positive(10))
      .field("hold_damping", c.hold_damping, Range::closed(0, 1000000.0))
      .field("hold_stiffness", c.hold_stiffness, Range::closed(0, 1000000.0))
      .field("startup_blend", c.startup_blend, Range::closed(0, 3600));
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

const char* torqueModeName(TorqueLaw::Mode mode) {
  switch (mode) {
    case TorqueLaw::Mode::startup:
      return "startup";
    case TorqueLaw::Mode::mpc:
      return "mpc";
    case TorqueLaw::Mode::safe_hold:
      return "safe_hold";
  }
  return "?";
}

}  // namespace poseservo
