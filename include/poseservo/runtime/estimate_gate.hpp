#pragma once
/// The gate between perception and the MPC: an object pose that jumps further than any object
/// moves in a few frames (a 180° flip, a wrong detection) is held off for `hold_off` seconds, and
/// the arm keeps servoing on the last plausible pose; a jump that persists longer is accepted (the
/// object really was moved). Used by the threaded `ServoRuntime` and by `runServoVirtual`.
///
/// With X_BO⁻ the last accepted pose at time t⁻ and J = (X_BO⁻)⁻¹ X_BO(t):
///   implausible  ⇔  |J.t| > max_translation  or  |log J.R| > max_rotation
///   accept X_BO(t) unless implausible and t − t⁻ < hold_off.
#include "poseservo/core/se3.hpp"

namespace poseservo {

class ConfigMap;

struct EstimateGateConfig {
  double max_translation = 0.1;  ///< m between two accepted estimates
  double max_rotation = 0.5;     ///< rad between two accepted estimates
  double hold_off = 0.5;         ///< s an implausible jump is held off before it is accepted
};
void readConfig(ConfigMap& map, EstimateGateConfig& config);

class EstimateGate {
 public:
  explicit EstimateGate(EstimateGateConfig config = {});
  /// The pose to servo on for the estimate X_BO captured at `t` (s): X_BO itself, or the last
  /// accepted pose while an implausible jump is held off (then `held` is set, when given).
  const SE3d& filter(double t, const SE3d& X_BO, bool* held = nullptr);
  /// Forgets the accepted pose (a new target, a track that was lost and found again elsewhere).
  void reset() { have_ = false; }
  bool hasAccepted() const { return have_; }
  long heldCount() const { return held_; }
  const EstimateGateConfig& config() const { return config_; }

 private:
  EstimateGateConfig config_;
  SE3d accepted_;
  double accepted_t_ = 0.0;
  bool have_ = false;
  long held_ = 0;
};

}  // namespace poseservo
