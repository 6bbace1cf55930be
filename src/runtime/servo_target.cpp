#include "poseservo/runtime/servo_target.hpp"

#include "poseservo/core/config.hpp"
#include "poseservo/core/error.hpp"

namespace poseservo {

void readConfig(ConfigMap& map, ServoTargetConfig& c) {
  map.field("gate", c.gate).field("motion", c.motion).field("integral", c.integral);
}

ServoTarget::ServoTarget(ServoTargetConfig config, const SE3d& X_OC_desired)
    : gate_(config.gate), filter_(config.motion), integrator_(config.integral), X_OC_desired_(X_OC_desired) {
  X_OC_desired.requireFinite("ServoTarget desired view");
}

void ServoTarget::setDesiredView(const SE3d& X_OC_desired) {
  X_OC_desired.requireFinite("ServoTarget desired view");
  const SE3d change = X_OC_desired_.inverse() * X_OC_desired;
  if (change.translation().norm() > 1e-9 || change.rotation().log().norm() > 1e-9) integrator_.reset();
  X_OC_desired_ = X_OC_desired;
}

bool ServoTarget::observe(double t, const SE3d& X_BO, bool lost) {
  if (lost) {
    gate_.reset(), filter_.reset();
    return false;
  }
  bool held = false;
  const SE3d& accepted = gate_.filter(t, X_BO, &held);
  if (!held) filter_.update(t, accepted);
  return held;
}

const control::CameraReference& ServoTarget::reference(double now, int knots, double dt, const SE3d& X_BC,
                                                       bool freeze) {
  require(ready(), "ServoTarget::reference: no object estimate yet");
  require(knots >= 0 && dt > 0, "ServoTarget::reference: knots >= 0 and dt > 0 required");
  const std::size_t n = std::size_t(knots + 1);
  reference_.X_BC.resize(n), reference_.V_C.resize(n);
  for (std::size_t k = 0; k < n; ++k) {
    const ObjectMotion m = filter_.predict(now + double(k) * dt);
    const SE3d X_BC_ref = m.X_BO * X_OC_desired_;
    if (k == 0) {
      uncorrected_ = X_BC_ref;
      if (!freeze && last_reference_ >= 0) integrator_.update(now - last_reference_, X_BC_ref, X_BC);
      last_reference_ = now;
    }
    reference_.X_BC[k] = integrator_.apply(X_BC_ref);
    const Eigen::Matrix3d R_CB = reference_.X_BC[k].rotationMatrix().transpose();
    const Eigen::Vector3d lever = reference_.X_BC[k].translation() - m.X_BO.translation();
    reference_.V_C[k] << R_CB * (m.v_B + m.w_B.cross(lever)), R_CB * m.w_B;
  }
  return reference_;
}

}  // namespace poseservo
