#include "poseservo/runtime/estimate_gate.hpp"

#include <cmath>

#include "poseservo/core/config.hpp"
#include "poseservo/core/error.hpp"

namespace poseservo {

void readConfig(ConfigMap& map, EstimateGateConfig& c) {
  map.field("max_translation", c.max_translation, Range::positive(100))
      .field("max_rotation", c.max_rotation, Range::positive(3.2))
      .field("hold_off", c.hold_off, Range::closed(0, 3600));
}

EstimateGate::EstimateGate(EstimateGateConfig config) : config_(config) {
  require(config.max_translation > 0 && config.max_rotation > 0 && config.hold_off >= 0,
          "EstimateGateConfig: max_translation > 0, max_rotation > 0 and hold_off >= 0 are required, got ",
          config.max_translation, ", ", config.max_rotation, ", ", config.hold_off);
}

const SE3d& EstimateGate::filter(double t, const SE3d& X_BO, bool* held) {
  if (held) *held = false;
  if (have_) {
    const SE3d jump = accepted_.inverse() * X_BO;
    const bool implausible = jump.translation().norm() > config_.max_translation ||
                             jump.rotation().log().norm() > config_.max_rotation;
    if (implausible && t - accepted_t_ < config_.hold_off) {
      ++held_;
      if (held) *held = true;
      return accepted_;
    }
  }
  accepted_ = X_BO, accepted_t_ = t, have_ = true;
  return accepted_;
}

}  // namespace poseservo
