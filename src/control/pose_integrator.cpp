#include "poseservo/control/pose_integrator.hpp"

#include <algorithm>

#include "poseservo/core/config.hpp"
#include "poseservo/core/error.hpp"

namespace poseservo::control {

void readConfig(ConfigMap& map, PoseIntegratorConfig& c) {
  map.field("gain", c.gain, Range::atLeast(0))
      .field("max_translation_error", c.max_translation_error, Range::atLeast(0))
      .field("max_rotation_error", c.max_rotation_error, Range::atLeast(0))
      .field("max_translation_offset", c.max_translation_offset, Range::atLeast(0))
      .field("max_rotation_offset", c.max_rotation_offset, Range::atLeast(0));
}

PoseIntegrator::PoseIntegrator(PoseIntegratorConfig config) : config_(config) {
  require(config.gain >= 0 && config.max_translation_error > 0 && config.max_rotation_error > 0 &&
              config.max_translation_offset > 0 && config.max_rotation_offset > 0,
          "PoseIntegratorConfig: gain must be >= 0 and the bounds > 0, got gain ", config.gain,
          ", max_translation_error ", config.max_translation_error, ", max_rotation_error ",
          config.max_rotation_error, ", max_translation_offset ", config.max_translation_offset,
          ", max_rotation_offset ", config.max_rotation_offset);
}

namespace {
Eigen::Vector3d saturated(const Eigen::Vector3d& v, double bound) {
  const double n = v.norm();
  return n > bound ? Eigen::Vector3d(v * (bound / n)) : v;
}
}  // namespace

void PoseIntegrator::update(double dt, const SE3d& X_BC_ref, const SE3d& X_BC) {
  if (!X_BC_ref.allFinite() || !X_BC.allFinite()) return;
  dt = std::clamp(dt, 0.0, 0.1);
  const Eigen::Vector3d e_t = X_BC_ref.translation() - X_BC.translation();
  const Eigen::Vector3d e_r = (X_BC_ref.rotation() * X_BC.rotation().inverse()).log();
  const double k = config_.gain * dt;
  offset_translation_ = saturated(offset_translation_ + k * saturated(e_t, config_.max_translation_error),
                                  config_.max_translation_offset);
  offset_rotation_ = saturated(offset_rotation_ + k * saturated(e_r, config_.max_rotation_error),
                               config_.max_rotation_offset);
}

SE3d PoseIntegrator::apply(const SE3d& X_BC_ref) const {
  return SE3d(SO3d::exp(offset_rotation_) * X_BC_ref.rotation(),
              X_BC_ref.translation() + offset_translation_);
}

}  // namespace poseservo::control
