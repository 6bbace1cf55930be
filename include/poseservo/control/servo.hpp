#pragma once
/// The servoing paper's optimal control problem and the MPC loop around it.
///
/// Running cost  w_v l_v + w_c l_c + l_x + l_u, terminal cost w_v l_v + w_c l_c + l_x, where
///   l_v = |log6(X_BC_ref(t_k)^-1 X_BC(q))|^2      camera frame C on the hand, B = robot base,
///   l_c = |V_C(q, v) - V_C_ref(t_k)|^2            V_C: the camera's twist in its own axes,
///   l_x = (x - x_ref,k)^T Qx (x - x_ref,k),       Qx = diag(q_weight, v_weight), x_ref,k = (q_rest,
///   v_ref,k), l_u = (u - g(q))^T Qu (u - g(q)),             Qu = diag(control_weight),
/// on torque-controlled dynamics (ABA with armature and joint damping), semi-implicit Euler.
/// X_BC_ref(t_k) = X_BO(t_k) X_OC_desired: where the camera should be at knot k (time t_k = t0 + k dt),
/// given the object's pose predicted for that time; V_C_ref(t_k) the camera's twist that follows
/// the object's (runtime/object_motion_filter.hpp), and v_ref,k = J_C(q0)⁺ V_C_ref(t_k) the joint
/// velocity that gives it (damped least squares on the camera Jacobian at the current state), so
/// the velocity regulariser damps motion relative to the object instead of holding the arm back.
/// A still target has the same X_BC_ref on every knot and V_C_ref = 0, v_ref = 0; then l_c damps
/// the camera's motion (w_c = 0 leaves the term out).

#include <memory>
#include <string>
#include <vector>

#include "poseservo/control/fddp.hpp"
#include "poseservo/control/free_fwd_dynamics.hpp"
#include "poseservo/control/riccati_feedback.hpp"

namespace poseservo {
class ConfigMap;
}

namespace poseservo::control {

struct ServoConfig {
  int knots = 30;
  double dt = 0.01;
  double placement_weight = 20.0;  ///< w_v
  double velocity_weight = 0.0;    ///< w_c (0: no camera-velocity term)
  double q_weight = 0.3;
  double v_weight = 3.0;
  double control_weight = 0.1;
  double armature = 0.1;
  std::string camera_frame = "camera_optical_frame";
  /// Threads that evaluate the knots (ShootingProblem::setThreads); 1 leaves the other cores
  /// to the feedback loop and the perception threads.
  int threads = 1;
};
void readConfig(ConfigMap& map, ServoConfig& config);

/// Per-knot camera references: pose X_BC (base frame) and twist V_C (camera axes, linear first,
/// m/s and rad/s) for knots 0..T. One entry of each: the same on every knot.
struct CameraReference {
  std::vector<SE3d> X_BC;
  std::vector<robot::Vector6<double>> V_C;
  /// A still target: X_BC_ref on every knot, zero twist.
  static CameraReference still(const SE3d& X_BC_ref) {
    return {{X_BC_ref}, {robot::Vector6<double>::Zero()}};
  }
};

class ServoProblem {
 public:
  /// `model` gets the configured armature; x_rest = (q_rest, 0) regularises the posture.
  ServoProblem(const robot::Modeld& model, const ServoConfig& config, const Eigen::VectorXd& x_rest);

  ShootingProblem<double>& problem() { return *problem_; }
  const robot::Modeld& model() const { return *model_; }
  std::shared_ptr<const robot::Modeld> modelPtr() const { return model_; }
  const ServoConfig& config() const { return config_; }
  int cameraFrame() const { return camera_frame_; }

  /// Sets the desired camera pose in the base frame on every knot (zero twist). Throws on NaN.
  void setCameraTarget(const SE3d& X_BC_ref) { setCameraReference(CameraReference::still(X_BC_ref)); }
  /// Sets knot k's pose and twist references (k = 0..T; one entry: every knot) and, with `q`
  /// (nq, the current configuration), the joint-velocity references J_C(q)⁺ V_C_ref. Throws
  /// InvalidArgument on another count or a non-finite entry.
  void setCameraReference(const CameraReference& reference, const Eigen::VectorXd* q = nullptr);
  /// Knot 0's pose reference.
  const SE3d& cameraTarget() const { return target_; }

 private:
  std::shared_ptr<const robot::Modeld> model_;
  ServoConfig config_;
  int camera_frame_;
  SE3d target_;
  Eigen::VectorXd x_rest_;
  std::unique_ptr<ShootingProblem<double>> problem_;
  /// setCameraReference's workspaces, so that an MPC step allocates nothing.
  std::unique_ptr<robot::Datad> jacobian_data_;
  Eigen::Matrix<double, 6, Eigen::Dynamic> jacobian_;
  std::vector<Eigen::VectorXd> v_ref_;  ///< knots + 1 joint velocities J+ V
  Eigen::VectorXd x_ref_;
  /// Per knot (the terminal last), the costs a reference moves; the velocity cost may be null.
  struct KnotCosts {
    FramePlacementCost<double>* placement = nullptr;
    FrameVelocityCost<double>* velocity = nullptr;
    StateCost<double>* state = nullptr;
  };
  std::vector<KnotCosts> knot_costs_;
};

enum class MpcStatus {
  ok,             ///< solved (converged or used its iteration budget)
  solver_failed,  ///< no descent: the previous command is kept
  invalid_input,  ///< NaN state or target: the previous command is kept
};

/// One MPC step per new state: set x0 and target, warm-start from the previous solution shifted
/// by one knot, run a fixed number of FDDP iterations, export the first knot's Riccati command.
/// Unless `solver_config` sets control bounds, the solver is box-FDDP on the effort limits.
class MpcController {
 public:
  /// Runs up to `iterations_per_step` FDDP iterations per step, and stops early once
  /// `time_budget` (> 0) has passed on `clock` (a RealClock when null), or on convergence.
  MpcController(ServoProblem& servo, FddpConfig solver_config = {}, int iterations_per_step = 1,
                Duration time_budget = Duration::zero(), Clock* clock = nullptr);

  MpcStatus step(Timestamp stamp, const Eigen::VectorXd& x, const SE3d& X_BC_ref) {
    return step(stamp, x, CameraReference::still(X_BC_ref));
  }
  /// As above with per-knot references (a moving target, ServoProblem::setCameraReference).
  MpcStatus step(Timestamp stamp, const Eigen::VectorXd& x, const CameraReference& reference);
  /// The command of the last successful step (invalid before the first).
  const RiccatiCommand<double>& command() const { return command_; }
  SolverFDDP<double>& solver() { return solver_; }
  SolverStatus lastSolverStatus() const { return last_status_; }
  /// Iterations run by the last step.
  int lastIterations() const { return last_iterations_; }

 private:
  ServoProblem& servo_;
  SolverFDDP<double> solver_;
  int iterations_;
  Duration time_budget_;
  RealClock real_clock_;
  Clock* clock_;
  Eigen::VectorXd q_;       ///< the measured configuration (a workspace)
  Timestamp last_stamp_;    ///< of the last step: the warm start shifts by the knots passed since
  double unshifted_ = 0.0;  ///< s passed and not yet shifted (MPC steps shorter than a knot)
  int last_iterations_ = 0;
  bool warm_ = false;
  std::vector<Eigen::VectorXd> xs_, us_;
  RiccatiCommand<double> command_;
  SolverStatus last_status_ = SolverStatus::max_iterations;
};

}  // namespace poseservo::control
