#pragma once
/// The simulated Panda behind the robot interface: a driver loop that wakes every period on the
/// wall clock (SCHED_FIFO when the process may), hands the plant's state to the callback, applies
/// its torque for one period (the plant `PlantConfig.engine` names: the own RK4 one or MuJoCo) and publishes
/// the true state for the simulated hand camera. Wake-up lateness is recorded as a real driver's jitter would
/// be; a period missed by more than one period counts as a missed deadline. With a world and the
/// object's motion the plant (MuJoCo: the own plant has no contact) has the table and moves the
/// object to its scripted pose before each period.
#include <atomic>
#include <functional>
#include <memory>
#include <vector>

#include "poseservo/core/latest_value.hpp"
#include "poseservo/runtime/robot_interface.hpp"
#include "poseservo/sim/panda_servo.hpp"

namespace poseservo {

class SimulatedRobot final : public RobotInterface {
 public:
  /// `object_motion`: X_BO at robot time t, s (none: the object stays at world.X_BO0).
  SimulatedRobot(const robot::Modeld& nominal, const PlantConfig& config, const Eigen::VectorXd& q0,
                 const PlantWorld& world = {}, std::function<SE3d(double)> object_motion = {});

  int dof() const override { return plant_->dof(); }
  double period() const override { return config_.dt; }
  void control(const ControlCallback& callback) override;
  void stop() override { stop_.store(true); }

  /// The plant's state after each period, for one reader (the simulated camera).
  LatestValue<RobotState>& truth() { return truth_; }
  /// µs each wake-up came after its due time (after control() returned).
  const std::vector<double>& latenessMicroseconds() const { return lateness_us_; }
  bool realtimePriority() const { return realtime_priority_; }
  /// Periods after which the arm touched the table or the object (after control() returned).
  long contactPeriods() const { return plant_->contactPeriods(); }

 private:
  PlantConfig config_;
  std::unique_ptr<Plant> plant_;  ///< config.engine's
  std::function<SE3d(double)> object_motion_;
  LatestValue<RobotState> truth_;
  std::atomic<bool> stop_{false};
  std::vector<double> lateness_us_;
  bool realtime_priority_ = false;
};

}  // namespace poseservo
