#pragma once
/// Closed-loop visual servoing of a simulated Panda: the plant (its own parameters, RK4 at 1 kHz,
/// damping, friction, torque and joint limits), scripted object motions, and the 1 kHz torque law
/// that wraps the Riccati feedback with a start-up blend and a watchdog. `runServoVirtual` closes
/// the loop in deterministic virtual time with the object pose known (no perception); the
/// `panda_servo` app adds the camera and OLT on threads.
#include <cmath>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "poseservo/control/servo.hpp"
#include "poseservo/core/camera.hpp"
#include "poseservo/core/se3.hpp"
#include "poseservo/perception/view_model.hpp"
#include "poseservo/robot/model.hpp"

namespace poseservo {

class ConfigMap;

/// Where the simulated arm differs from the controller's model.
struct PlantConfig {
  double mass_scale = 1.02;  ///< every link's mass and inertia times this (the controller assumes 1)
  double damping = 0.3;      ///< N m s / rad viscous damping per joint (the controller models the URDF's)
  double coulomb_friction = 0.1;  ///< N m, smoothed over 0.01 rad/s
  double dt = 0.001;              ///< s, one RK4 step
};
void readConfig(ConfigMap& map, PlantConfig& config);

/// The simulated Panda behind a robot interface: torques in, state out.
class SimulatedPanda {
 public:
  SimulatedPanda(const robot::Modeld& nominal, const PlantConfig& config, const Eigen::VectorXd& q0);
  /// Applies `tau`, saturated to the effort limits, for one dt (RK4). A joint reaching a position
  /// limit stops there. Throws InvalidArgument on a NaN torque (the caller's bug).
  void step(const Eigen::VectorXd& tau);
  Eigen::VectorXd state() const;  ///< (q, v)
  double time() const { return time_; }
  const Eigen::VectorXd& appliedTorque() const { return applied_; }
  const robot::Modeld& model() const { return plant_; }

 private:
  Eigen::VectorXd acceleration(const Eigen::VectorXd& q, const Eigen::VectorXd& v,
                               const Eigen::VectorXd& tau);
  robot::Modeld plant_;
  robot::Datad data_;
  PlantConfig config_;
  Eigen::VectorXd q_, v_, applied_;
  double time_ = 0.0;
};

/// Scripted motion of the object in the robot base frame B, from its start pose.
struct ObjectMotionConfig {
  std::string motion = "drift";  ///< still | drift (slow circle) | handheld (drift + tremor) | steps
  double amplitude = 0.04;       ///< m (drift radius, step size)
  double period = 8.0;           ///< s (drift circle, time between steps)
};
void readConfig(ConfigMap& map, ObjectMotionConfig& config);
SE3d objectPose(const ObjectMotionConfig& config, const SE3d& X_BO_start, double t);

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
  TorqueLaw(const robot::Modeld& model, const ServoControllerConfig& config, const Eigen::VectorXd& q_hold);
  /// `command` may be null (none yet). Never throws; tau is within the effort limits.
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

/// A virtual-time closed loop: the object pose known, or seen by the camera through OLT.
struct ServoRunConfig {
  double duration = 3.0;
  ServoControllerConfig controller{};
  PlantConfig plant{};
  ObjectMotionConfig object{"still"};
  Eigen::VectorXd q0{};                             ///< empty: the Panda's ready pose
  double object_distance = 0.5;                     ///< m in front of the camera at start
  double target_step_deg = 0.0;                     ///< the desired camera pose orbits the object by this ...
  double target_step_time = 0.2;                    ///< ... at this time (the paper's step response)
  double mpc_stall_from = -1, mpc_stall_to = -1;    ///< fault injection: no MPC solution in [from, to)
  double track_lost_from = -1, track_lost_to = -1;  ///< fault injection: perception says lost
  // Perception in the loop (virtual time: rendering and tracking are real, their durations modelled).
  bool perception = false;                   ///< render the hand camera and track the object with OLT
  std::string object_name = "textured_box";  ///< built-in object or mesh path (metres)
  CameraIntrinsics camera = smallCamera();
  double camera_rate = 30.0;  ///< Hz
  std::string localizer =
      "replay";  ///< "replay": ground truth + recorded errors; "ppf": the mesh-only localizer
  double localizer_latency = 0.25;  ///< s, modelled time of one localization (virtual time)
  std::string localizer_errors{};   ///< ycbv_keyframe_poses folder; empty: Gaussian, CosyPose-sized
  ViewModelConfig view_model{};
  std::string view_model_cache{};  ///< file; empty: build every run
  std::string ppf_model_cache{};   ///< file for the PPF model; empty: build every run
  static CameraIntrinsics smallCamera() {
    CameraIntrinsics c;
    c.width = 320, c.height = 240, c.fx = c.fy = 300, c.cx = 159.5, c.cy = 119.5;
    return c;
  }
};

struct ServoSample {
  double t = 0;
  double position_error = 0, rotation_error = 0;  ///< camera vs its reference: m, rad
  double estimate_error = std::nan("");           ///< m, object position estimate vs truth (perception)
  double max_torque_ratio = 0;                    ///< max |tau_i| / limit_i
  TorqueLaw::Mode mode = TorqueLaw::Mode::startup;
  Eigen::VectorXd q, tau;
};

struct ServoRunResult {
  std::vector<ServoSample> samples;  ///< 100 Hz
  long watchdog_trips = 0, mpc_steps = 0, mpc_failures = 0;
  double max_torque_ratio = 0;
  double settling_time =
      -1;  ///< s after the step until the rotation error stays below 5 % of the step (-1: never)
  double final_position_error = 0, final_rotation_error = 0;
  long frames = 0, lost_frames = 0;  ///< perception
};

/// The Panda ready pose (q) and the camera frame's pose X_BC there.
Eigen::VectorXd pandaReadyPose();
ServoRunResult runServoVirtual(const robot::Modeld& model, const ServoRunConfig& config);

}  // namespace poseservo
