#pragma once
/// The object's motion from OLT's time-stamped estimates X_BO(t_i) (t_i: capture times on the
/// robot's clock, B = robot base): a constant-velocity model fitted by least squares over the
/// estimates of the last `window` seconds, predicted to any time — the MPC's knots t_k ahead of
/// now, so the estimate's age (capture to now) and the horizon are both accounted for.
///
/// With the newest estimate (t_n, R_n, p_n) and τ_i = t_i − t_n, each coordinate of
///   p_i  (base, m, over `window`)   and   r_i = log(R_i R_nᵀ)  (base axes, rad, over `rotation_window`)
/// is fitted as y_i ≈ a + b τ_i (ordinary least squares; the rotation's own window because its
/// noise, times the camera's distance, moves the camera reference most); the prediction at t is
///   p(t) = a_p + b_p τ,   R(t) = exp(a_r + b_r τ) R_n,   τ = clamp(t − t_n, −window, max_horizon),
/// with the linear velocity v_B = b_p (of the object's origin) and angular velocity ω_B = b_r,
/// each clamped to its bound. Fewer than `min_samples` estimates: the newest pose, no velocity.
/// An estimate further than `restart_translation` / `restart_rotation` from the prediction (a
/// jump the EstimateGate let through because it persisted: the object was moved) restarts the fit.
#include <deque>

#include "poseservo/core/se3.hpp"

namespace poseservo {

class ConfigMap;

struct ObjectMotionFilterConfig {
  bool predict = true;                ///< false: the newest estimate, no velocity (a still target)
  double window = 0.4;                ///< s of estimates in the fit of the position
  double rotation_window = 0.6;       ///< s of estimates in the fit of the rotation
  int min_samples = 4;                ///< fewer: no velocity
  double max_horizon = 0.5;           ///< s beyond the newest estimate the velocity is extrapolated
  double max_speed = 0.5;             ///< m/s bound of the fitted velocity
  double max_angular_speed = 2.0;     ///< rad/s
  double restart_translation = 0.02;  ///< m from the prediction: restart the fit (a step of the object)
  double restart_rotation = 0.2;      ///< rad
};
void readConfig(ConfigMap& map, ObjectMotionFilterConfig& config);

/// The object's predicted pose and velocity at one time.
struct ObjectMotion {
  SE3d X_BO;
  Eigen::Vector3d v_B = Eigen::Vector3d::Zero();  ///< m/s, of the object's origin, base axes
  Eigen::Vector3d w_B = Eigen::Vector3d::Zero();  ///< rad/s, base axes
};

class ObjectMotionFilter {
 public:
  /// Throws InvalidArgument on non-positive window, bounds or min_samples < 2.
  explicit ObjectMotionFilter(ObjectMotionFilterConfig config = {});
  /// Adds the estimate captured at t (s). One not newer than the newest, or not finite, is ignored
  /// (returns false).
  bool update(double t, const SE3d& X_BO);
  /// Forgets the estimates (a lost track, a new object).
  void reset() { samples_.clear(), fitted_ = false; }
  bool empty() const { return samples_.empty(); }
  /// The pose and velocity at time t (s); requires !empty().
  ObjectMotion predict(double t) const;
  /// Fits that restarted on a jump.
  long restarts() const { return restarts_; }
  const ObjectMotionFilterConfig& config() const { return config_; }

 private:
  struct Sample {
    double t;
    SE3d X_BO;
  };
  void fit();
  /// a, b of the least-squares line through (τ_i, y_i) over the samples of the last `window` s.
  template <class Value>
  bool fitLine(double window, const Value& value, Eigen::Vector3d& a, Eigen::Vector3d& b) const;
  ObjectMotionFilterConfig config_;
  std::deque<Sample> samples_;
  bool fitted_ = false;
  Eigen::Vector3d a_p_, b_p_, a_r_, b_r_;  ///< the fit about the newest sample (see above)
  long restarts_ = 0;
};

}  // namespace poseservo
