#pragma once
/// Integral action on the camera pose: where the MPC's model is wrong (link masses, friction, the
/// posture regulariser's pull), the camera settles off its reference by a steady offset. The
/// integrator learns that offset and moves the OCP's target by it, in the base frame B:
///
///   e_t = t_ref − t_BC(q),   e_r = log(R_ref R_BC(q)ᵀ)            (base axes; m, rad)
///   z_t ← clamp(z_t + k_i sat(e_t, e_max,t) dt, max_offset_t)     likewise z_r with the rotation limits
///   X_BC_target = (exp(z_r) R_ref, t_ref + z_t)
///
/// The error is saturated before it is integrated and the offset clamped (anti-windup: a transient
/// such as a step of the object adds little, a large offset is learnt at k_i e_max per second).
/// The owner freezes it (no update) while the arm is in the safe hold or the MPC does not servo,
/// and resets it on a new target.
#include "poseservo/core/se3.hpp"

namespace poseservo {
class ConfigMap;
}

namespace poseservo::control {

struct PoseIntegratorConfig {
  double gain = 3.0;                     ///< k_i, 1/s (0: off)
  double max_translation_error = 0.005;  ///< m, e_max,t: larger errors count as this
  double max_rotation_error = 0.005;     ///< rad, e_max,r
  double max_translation_offset = 0.1;   ///< m, |z_t| bound
  double max_rotation_offset = 0.1;      ///< rad, |z_r| bound
};
void readConfig(ConfigMap& map, PoseIntegratorConfig& config);

class PoseIntegrator {
 public:
  /// Throws InvalidArgument on a negative gain or a non-positive bound.
  explicit PoseIntegrator(PoseIntegratorConfig config = {});
  /// Integrates the error of the camera at X_BC against X_BC_ref over `dt` s (clamped to [0, 0.1]).
  void update(double dt, const SE3d& X_BC_ref, const SE3d& X_BC);
  /// The reference moved by the learnt offset.
  SE3d apply(const SE3d& X_BC_ref) const;
  void reset() { offset_translation_.setZero(), offset_rotation_.setZero(); }
  const Eigen::Vector3d& translationOffset() const { return offset_translation_; }
  const Eigen::Vector3d& rotationOffset() const { return offset_rotation_; }
  const PoseIntegratorConfig& config() const { return config_; }

 private:
  PoseIntegratorConfig config_;
  Eigen::Vector3d offset_translation_ = Eigen::Vector3d::Zero(), offset_rotation_ = Eigen::Vector3d::Zero();
};

}  // namespace poseservo::control
