#pragma once
/// Closed-loop visual servoing of a simulated Panda: the plant (its own parameters, RK4 at 1 kHz,
/// damping, friction, torque and joint limits) and `runServoVirtual`, the loop on one thread in
/// deterministic virtual time (the object pose known, or seen through the rendered camera and
/// OLT) with the runtime's TorqueLaw and EstimateGate. The threaded loop is `ServoRuntime`
/// (runtime/) over `SimulatedRobot` and `RenderedHandCamera`.
#include <cmath>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "poseservo/control/servo.hpp"
#include "poseservo/core/se3.hpp"
#include "poseservo/perception/olt.hpp"
#include "poseservo/robot/model.hpp"
#include "poseservo/runtime/servo_target.hpp"
#include "poseservo/runtime/torque_law.hpp"
#include "poseservo/sim/servo_scene.hpp"

namespace poseservo {

class ConfigMap;

/// Where the simulated arm differs from the controller's model.
struct PlantConfig {
  /// Which simulator integrates the arm: "own" (ABA, RK4, below) or "mujoco" (MuJoCo's
  /// mj_step on the same URDF, sim/mujoco_panda.hpp; needs a build with libmujoco-dev).
  std::string engine = "own";
  double mass_scale = 1.02;  ///< every link's mass and inertia times this (the controller assumes 1)
  double damping = 0.3;      ///< N m s / rad viscous damping per joint (the controller models the URDF's)
  double coulomb_friction = 0.1;  ///< N m, smoothed over 0.01 rad/s
  double dt = 0.001;              ///< s, one RK4 step
  Eigen::VectorXd disturbance{};  ///< N m, a constant torque added at each joint (empty: none)
  /// m, the links' capsules in MuJoCo (0: no contact); the own plant has no contact
  double collision_radius = 0.06;
  /// kg m^2, rotor inertia on every joint's mass-matrix diagonal, in both plants (the nominal has none)
  double armature = 0.0;
};
void readConfig(ConfigMap& map, PlantConfig& config);
/// Checks a plant's config and start pose against the nominal model; InvalidArgument naming `plant`.
void checkPlantArguments(const char* plant, const PlantConfig& config, const robot::Modeld& nominal,
                         const Eigen::VectorXd& q0);

/// What the arm can touch, in the base frame B. Only the MuJoCo plant models contact.
struct PlantWorld {
  /// z of the table's top, m; no table when NaN. The table is a 5 cm slab over `table_x` x
  /// `table_y` in front of the arm (the arm stands beside it, not on it).
  double table_top = std::nan("");
  Eigen::Vector2d table_x{0.25, 1.25}, table_y{-0.6, 0.6};  ///< m, its extent in B
  /// The object: a box in its frame O (none when the half extents are zero) at X_BO0.
  Eigen::Vector3d object_center = Eigen::Vector3d::Zero(), object_half_extents = Eigen::Vector3d::Zero();
  SE3d X_BO0{};
};

/// The scene's table and object (its mesh's bounds) as the plant's world.
PlantWorld plantWorld(const ServoScene& scene);

/// A simulated arm: torques in, state out, one period per step. The nominal model's joint order.
class Plant {
 public:
  virtual ~Plant() = default;
  /// Applies `tau` (nv, N m), saturated to the effort limits, for one period. Throws
  /// InvalidArgument on a wrong size or a NaN torque (the caller's bug).
  virtual void step(const Eigen::VectorXd& tau) = 0;
  virtual Eigen::VectorXd state() const = 0;  ///< (q, v)
  virtual double time() const = 0;            ///< s since the start
  virtual const Eigen::VectorXd& appliedTorque() const = 0;
  virtual int dof() const = 0;
  /// The scripted object is at X_BO from the next step on (a plant without contact ignores it).
  virtual void moveObject(const SE3d& X_BO) { (void)X_BO; }
  /// Periods so far after which the arm touched the table or the object (0 without contact).
  virtual long contactPeriods() const { return 0; }
};

/// The plant `config.engine` names, for the nominal Panda (loadPanda()) starting at rest at q0,
/// in `world`. Throws InputError for an unknown engine, or "mujoco" in a build without MuJoCo.
std::unique_ptr<Plant> makePlant(const robot::Modeld& nominal, const PlantConfig& config,
                                 const Eigen::VectorXd& q0, const PlantWorld& world = {});

/// The own simulated Panda: ABA with the plant's masses, RK4.
class SimulatedPanda final : public Plant {
 public:
  SimulatedPanda(const robot::Modeld& nominal, const PlantConfig& config, const Eigen::VectorXd& q0);
  /// Applies `tau`, saturated to the effort limits, for one dt (RK4). A joint reaching a position
  /// limit stops there.
  void step(const Eigen::VectorXd& tau) override;
  Eigen::VectorXd state() const override;  ///< (q, v)
  double time() const override { return time_; }
  const Eigen::VectorXd& appliedTorque() const override { return applied_; }
  int dof() const override { return plant_.nv; }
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

/// A virtual-time closed loop: the object pose known, or seen by the camera through OLT.
struct ServoRunConfig {
  double duration = 3.0;
  ServoControllerConfig controller{};
  PlantConfig plant{};
  Eigen::VectorXd q0{};                             ///< empty: the Panda's ready pose
  double target_step_deg = 0.0;                     ///< the desired camera pose orbits the object by this ...
  double target_step_time = 0.2;                    ///< ... at this time (the paper's step response)
  double mpc_stall_from = -1, mpc_stall_to = -1;    ///< fault injection: no MPC solution in [from, to)
  double track_lost_from = -1, track_lost_to = -1;  ///< fault injection: perception says lost
  /// The object, its motion, the camera and the localizer. `scene.perception`: render the hand
  /// camera and track the object with OLT (rendering and tracking are real, their durations
  /// modelled; `scene.localizer_latency` is the modelled time of one localization); off by default
  /// here: the object pose is known.
  ServoSceneConfig scene = knownObjectScene();
  double camera_rate = 30.0;    ///< Hz
  double camera_latency = 0.0;  ///< s from a frame's capture until its estimate reaches the MPC
  ServoTargetConfig target{};   ///< between the object estimates and the MPC (gate, motion filter, integral)
  OltConfig olt{};              ///< the OLT scheduler's rules, as in the real-time runtime
  static ServoSceneConfig knownObjectScene() {
    ServoSceneConfig c;
    c.perception = false;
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
  double position_error_median = 0, position_error_p90 = 0;  ///< m, camera vs reference, second half
  long frames = 0, lost_frames = 0;                          ///< perception
  long gate_held = 0;                                        ///< estimates the gate held off
  long contact_periods = 0;    ///< periods after which the arm touched the table or object (MuJoCo)
  double torque_rate_rms = 0;  ///< N m/s, RMS over joints of d tau / dt between the 100 Hz samples
};

/// The Panda ready pose (q).
Eigen::VectorXd pandaReadyPose();
/// The joints loadPanda() locks, and where: both fingers at 0.02 m.
const std::map<std::string, double>& pandaLockedJoints();
/// The Panda of data/panda.urdf (with its eye-in-hand camera frame), fingers locked at 0.02 m: 7 DoF.
robot::Modeld loadPanda();
ServoRunResult runServoVirtual(const robot::Modeld& model, const ServoRunConfig& config);
/// virtual_log.csv and virtual_summary.json in `dir` (created; written atomically).
void writeVirtualServoLog(const std::string& dir, const ServoRunConfig& config, const ServoRunResult& result);

}  // namespace poseservo
