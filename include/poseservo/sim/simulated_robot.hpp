#pragma once
/// The simulated Panda behind the robot interface: a driver loop that wakes every period on the
/// wall clock (SCHED_FIFO when the process may), hands the plant's state to the callback, applies
/// its torque for one period (the plant `PlantConfig.engine` names: the own RK4 one or MuJoCo) and publishes
/// the true state for the simulated hand camera. Wake-up lateness is recorded as a real driver's jitter would
/// be; a period missed by more than one period counts as a missed deadline.
#include <atomic>
#include <memory>
#include <vector>

#include "poseservo/core/latest_value.hpp"
#include "poseservo/runtime/robot_interface.hpp"
#include "poseservo/sim/panda_servo.hpp"

namespace poseservo {

class SimulatedRobot final : public RobotInterface {
 public:
  SimulatedRobot(const robot::Modeld& nominal, const PlantConfig& config, const Eigen::VectorXd& q0);

  int dof() const override { return plant_->dof(); }
  double period() const override { return config_.dt; }
  void control(const ControlCallback& callback) override;
  void stop() override { stop_.store(true); }

  /// The plant's state after each period, for one reader (the simulated camera).
  LatestValue<RobotState>& truth() { return truth_; }
  /// µs each wake-up came after its due time (after control() returned).
  const std::vector<double>& latenessMicroseconds() const { return lateness_us_; }
  bool realtimePriority() const { return realtime_priority_; }

 private:
  PlantConfig config_;
  std::unique_ptr<Plant> plant_;  ///< config.engine's
  LatestValue<RobotState> truth_;
  std::atomic<bool> stop_{false};
  std::vector<double> lateness_us_;
  bool realtime_priority_ = false;
};

}  // namespace poseservo
