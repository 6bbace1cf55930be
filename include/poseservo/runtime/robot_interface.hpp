#pragma once
/// The contract of a torque-controlled arm driver, in the shape of libfranka's torque-control
/// callback: the driver owns the real-time loop and calls back once per period with the measured
/// state; the callback answers the joint torques for that period. A real arm's driver (libfranka,
/// a ros2_control hardware interface, an EtherCAT master) wraps itself in this; `SimulatedRobot`
/// (sim/simulated_robot.hpp) is the simulated Panda behind it.
///
///   class MyArm final : public RobotInterface {
///     int dof() const override { return 7; }
///     double period() const override { return 0.001; }
///     void control(const ControlCallback& cb) override {        // blocks, on the driver's thread
///       robot.control([&](const franka::RobotState& s, franka::Duration d) {
///         state.time += d.toSec(); state.q = ...; state.dq = ...;
///         state.missed_deadlines += d.toMSec() > 1 ? d.toMSec() - 1 : 0;
///         const bool go_on = cb(state, tau) && !stop_requested;
///         franka::Torques out(...tau...); out.motion_finished = !go_on; return out;
///       });
///     }
///     void stop() override { stop_requested = true; }
///   };
#include <atomic>
#include <functional>

#include <Eigen/Core>

namespace poseservo {

/// What the driver measured at the start of one period.
struct RobotState {
  double time = 0.0;          ///< s, the driver's time stamp (the clock the camera stamps frames on)
  Eigen::VectorXd q, dq;      ///< rad, rad/s; dof() entries each
  long missed_deadlines = 0;  ///< periods so far that the driver could not serve on time (cumulative)
};

class RobotInterface {
 public:
  /// Called once per period on the driver's thread: reads `state`, writes `tau` (dof() entries,
  /// N m; holds the previous torque on entry). Returns false to end the control loop. It must
  /// not block: ServoRuntime's callback only reads lock-free slots.
  using ControlCallback = std::function<bool(const RobotState& state, Eigen::VectorXd& tau)>;

  virtual ~RobotInterface() = default;
  virtual int dof() const = 0;
  /// s between two callbacks (0.001 for a Panda at 1 kHz).
  virtual double period() const = 0;
  /// Runs the driver's control loop on the calling thread until the callback returns false or
  /// stop() is called; may throw when the arm cannot be commanded (the message says why).
  virtual void control(const ControlCallback& callback) = 0;
  /// From any thread: control() returns after the current period.
  virtual void stop() = 0;
};

}  // namespace poseservo
