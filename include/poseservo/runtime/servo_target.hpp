#pragma once
/// What the MPC servos toward, from the object estimates: EstimateGate (holds off implausible
/// jumps) → ObjectMotionFilter (the object's pose at each knot's time) → X_BC_ref(t_k) =
/// X_BO(t_k) X_OC_desired, moved by the PoseIntegrator's learnt offset, and the camera twist that
/// follows the object:
///   v_C = R_BCᵀ (v_B + ω_B × (p_BC − p_BO)),   ω_C = R_BCᵀ ω_B.
/// Used by the threaded `ServoRuntime` (MPC thread) and by `runServoVirtual`, so both modes servo
/// on the same reference.
#include "poseservo/control/pose_integrator.hpp"
#include "poseservo/control/servo.hpp"
#include "poseservo/runtime/estimate_gate.hpp"
#include "poseservo/runtime/object_motion_filter.hpp"

namespace poseservo {

class ConfigMap;

struct ServoTargetConfig {
  EstimateGateConfig gate{};
  ObjectMotionFilterConfig motion{};
  control::PoseIntegratorConfig integral{};
};
void readConfig(ConfigMap& map, ServoTargetConfig& config);

class ServoTarget {
 public:
  ServoTarget(ServoTargetConfig config, const SE3d& X_OC_desired);
  /// A new desired view of the object; a change resets the integral (a new target).
  void setDesiredView(const SE3d& X_OC_desired);
  const SE3d& desiredView() const { return X_OC_desired_; }
  /// An estimate of the object captured at t (s, robot clock). `lost`: the filter and gate forget
  /// the object (it is followed again from the next good estimate). Returns true when the gate
  /// held the estimate off.
  bool observe(double t, const SE3d& X_BO, bool lost = false);
  /// True once an estimate has been accepted since the last loss.
  bool ready() const { return !filter_.empty(); }
  /// The references for the MPC step at `now` (s) over `knots` + 1 knots `dt` apart, with the
  /// camera at X_BC: first integrates the error of X_BC against the knot-0 reference over the time
  /// since the previous call, unless `freeze` (safe hold, no servoing). Requires ready().
  const control::CameraReference& reference(double now, int knots, double dt, const SE3d& X_BC,
                                            bool freeze = false);
  /// Knot 0's reference without the integral offset (where the camera should be now).
  const SE3d& uncorrected() const { return uncorrected_; }
  control::PoseIntegrator& integrator() { return integrator_; }
  const ObjectMotionFilter& filter() const { return filter_; }
  long heldCount() const { return gate_.heldCount(); }

 private:
  EstimateGate gate_;
  ObjectMotionFilter filter_;
  control::PoseIntegrator integrator_;
  SE3d X_OC_desired_;
  SE3d uncorrected_;
  double last_reference_ = -1;
  control::CameraReference reference_;
};

}  // namespace poseservo
