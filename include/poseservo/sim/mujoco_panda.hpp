#pragma once
/// The arm simulated by MuJoCo (libmujoco-dev, Apache-2.0): an independent plant for the closed
/// loop, so that an error shared by the controller's dynamics and the own plant can show.
///
/// The MJCF is written from the robot description (`mujocoXml`): one body per URDF link, its
/// frame the link frame (a joint's origin places the child body, the joint sits at the body's
/// origin about the URDF axis), the inertial as given (MuJoCo diagonalises it), locked joints
/// fixed at their position. The plant's parameters (PlantConfig) enter as MuJoCo's own: masses
/// and inertias scaled, viscous `damping` per joint, `frictionloss` (MuJoCo's dry friction, a
/// constraint: it holds a joint still below the threshold, where the own plant smooths Coulomb
/// friction with tanh(v / 0.01)), joint limits as MuJoCo's soft limit constraints (the own plant
/// stops a joint inelastically), gravity -9.81 z, MuJoCo's RK4 at dt (as the own plant; "Euler",
/// MuJoCo's default, is an option of the MJCF writer). The effort limits saturate the torque
/// before MuJoCo sees it.
///
/// Contact (the own plant has none): with `collision_radius` > 0 every link with mass gets a
/// capsule of that radius along each of its bones (the link origin to each child joint's origin;
/// a sphere where there is no bone), massless, so the dynamics are unchanged. The world can hold
/// a table (a fixed box) and the object (a box about its bounds on a mocap body, moved by the
/// script). The arm touches the world only, never itself (contype 1 / conaffinity 2 against the
/// world's 2 / 1): the Panda's own self-collision avoidance is not modelled. Without any
/// collision geometry contacts are off.
#include <map>
#include <memory>
#include <optional>
#include <string>

#include <Eigen/Core>

#include "poseservo/robot/description.hpp"
#include "poseservo/robot/model.hpp"
#include "poseservo/sim/panda_servo.hpp"

namespace poseservo {

/// A box: its centre and half extents, m, in the frame of what holds it.
struct MujocoBox {
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  Eigen::Vector3d half_extents = Eigen::Vector3d::Zero();
};

/// What the MJCF of a robot description holds beyond the description.
struct MujocoModelOptions {
  std::map<std::string, double> locked_joints;  ///< joint name -> position: fixed there
  double mass_scale = 1.0;                      ///< every mass and inertia times this
  double damping = 0.0;                         ///< N m s / rad on every movable joint
  double frictionloss = 0.0;                    ///< N m on every movable joint
  double armature = 0.0;                        ///< kg m^2 on every movable joint
  double timestep = 0.001;                      ///< s
  std::string integrator = "RK4";               ///< MuJoCo's: "RK4" (as the own plant) or "Euler"
  bool limits = true;                           ///< the URDF's position limits as constraints
  double collision_radius = 0.0;                ///< m, the links' capsules; 0: none
  std::optional<MujocoBox> table;               ///< a fixed box in the world frame (geom "table")
  std::optional<MujocoBox> object;              ///< in the object frame, on the mocap body "object"
};

/// The MJCF text of `description`. Throws InputError for an unknown locked joint.
std::string mujocoXml(const robot::RobotDescription& description, const MujocoModelOptions& options);

/// True when this build has MuJoCo.
bool mujocoAvailable();

/// The Panda of data/panda.urdf (fingers locked at 0.02 m, as loadPanda()) in MuJoCo, with the
/// capsules of PlantConfig.collision_radius and the table and object of `world`.
class MujocoPanda final : public Plant {
 public:
  /// `nominal` gives the joint order and the effort limits. Throws InputError when MuJoCo cannot
  /// compile the model (its message), InvalidArgument for a wrong q0 or world.
  MujocoPanda(const robot::Modeld& nominal, const PlantConfig& config, const Eigen::VectorXd& q0,
              const PlantWorld& world = {});
  ~MujocoPanda() override;
  MujocoPanda(const MujocoPanda&) = delete;
  MujocoPanda& operator=(const MujocoPanda&) = delete;

  void step(const Eigen::VectorXd& tau) override;
  Eigen::VectorXd state() const override;
  double time() const override;
  const Eigen::VectorXd& appliedTorque() const override { return applied_; }
  int dof() const override { return int(applied_.size()); }
  void moveObject(const SE3d& X_BO) override;
  long contactPeriods() const override { return contact_periods_; }
  /// Where MuJoCo has the object's body (identity without an object), and the contacts now.
  SE3d objectPose() const;
  int contactCount() const;
  /// The lowest point of the moving links' collision geometry, m (base z); +inf without any.
  double lowestArmPoint() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  Eigen::VectorXd applied_;
  long contact_periods_ = 0;
};

}  // namespace poseservo
