#pragma once
/// The 1 kHz torque law of a torque-controlled arm: Riccati feedback on the newest MPC command
/// (τ = τ0 + K0 (x0 − x), control/riccati_feedback.hpp), blended in from a joint hold at start-up,
/// and a safe hold τ = g(q) − D v when the command is stale or the track is lost. What a real
/// driver's control callback evaluates; `ServoRuntime` and the virtual-time loop both use it.
#include <Eigen/Core>

#include "poseservo/control/riccati_feedback.hpp"
#include "poseservo/control/servo.hpp"
#include "poseservo/robot/model.hpp"

namespace poseservo {

class ConfigMap;

/// The OCP with w_v = 100: with this project's cost scaling (running costs times dt) the paper's
/// w_v = 20 settles a 10 degree step in more than 4 s (docs/PANDA_SERVO.md).
inline control::ServoConfig servoDefaults() {
  control::ServoConfig c;
  c.placement_weight = 100.0;
  return c;
}

struct ServoControllerConfig {
  control::ServoConfig ocp = servoDefaults();
  int mpc_iterations = 1;          ///< FDDP iterations per MPC step
  double mpc_rate = 100.0;         ///< Hz
  double watchdog_timeout = 0.05;  ///< s: an older MPC command means a safe hold
  double hold_damping = 8.0;       ///< N m s / rad of the safe hold (gravity + damping)
  double hold_stiffness = 60.0;    ///< N m / rad of the start-up joint hold
  double startup_blend = 0.5;      ///< s from the joint hold to the MPC torque
};
void readConfig(ConfigMap& map, ServoControllerConfig& config);

/// The 1 kHz torque: Riccati feedback on the newest MPC command, blended in from a joint hold at
/// start-up, and a safe hold (gravity + damping) when the command is stale or the track is lost.
class TorqueLaw {
 public:
  enum class Mode { startup, mpc, safe_hold };
  /// `model` must outlive the law; `q_hold` (nq) is the start-up hold posture.
  TorqueLaw(const robot::Modeld& model, const ServoControllerConfig& config, const Eigen::VectorXd& q_hold);
  /// t in s on the command's clock, x = (q, v). `command` may be null (none yet). Never throws;
  /// tau (nv) is within the effort limits.
  Mode evaluate(double t, const Eigen::VectorXd& x, const control::RiccatiCommand<double>* command,
                bool track_lost, Eigen::VectorXd& tau);
  long watchdogTrips() const { return trips_; }

 private:
  const robot::Modeld& model_;
  robot::Datad data_;
  ServoControllerConfig config_;
  control::RiccatiFeedback<double> feedback_;
  Eigen::VectorXd q_hold_, hold_, mpc_tau_;
  double first_command_ = -1.0;
  Mode last_ = Mode::startup;
  long trips_ = 0;
};

const char* torqueModeName(TorqueLaw::Mode mode);

}  // namespace poseservo
