#include "poseservo/runtime/object_motion_filter.hpp"

#include <algorithm>
#include <cmath>

#include "poseservo/core/config.hpp"
#include "poseservo/core/error.hpp"

namespace poseservo {

void readConfig(ConfigMap& map, ObjectMotionFilterConfig& c) {
  map.field("predict", c.predict)
      .field("window", c.window, Range::positive(3600))
      .field("rotation_window", c.rotation_window, Range::positive(3600))
      .field("min_samples", c.min_samples, Range::closed(2, 100000))
      .field("max_horizon", c.max_horizon, Range::closed(0, 3600))
      .field("max_speed", c.max_speed, Range::closed(0, 1000))
      .field("max_angular_speed", c.max_angular_speed, Range::closed(0, 1000))
      .field("restart_translation", c.restart_translation, Range::positive(100))
      .field("restart_rotation", c.restart_rotation, Range::positive(3.2));
}

ObjectMotionFilter::ObjectMotionFilter(ObjectMotionFilterConfig config) : config_(config) {
  require(config.window > 0 && config.rotation_window > 0 && config.min_samples >= 2 &&
              config.max_horizon >= 0 && config.max_speed > 0 && config.max_angular_speed > 0 &&
              config.restart_translation > 0 && config.restart_rotation > 0,
          "ObjectMotionFilterConfig: window, rotation_window, max_speed, max_angular_speed, "
          "restart_translation and "
          "restart_rotation must be > 0, max_horizon >= 0 and min_samples >= 2; got window ",
          config.window, ", rotation_window ", config.rotation_window, ", min_samples ", config.min_samples,
          ", max_horizon ", config.max_horizon, ", max_speed ", config.max_speed, ", max_angular_speed ",
          config.max_angular_speed, ", restart_translation ", config.restart_translation,
          ", restart_rotation ", config.restart_rotation);
}

bool ObjectMotionFilter::update(double t, const SE3d& X_BO) {
  if (!std::isfinite(t) || !X_BO.allFinite()) return false;
  if (!samples_.empty()) {
    if (!(t > samples_.back().t)) return false;
    const ObjectMotion predicted = predict(t);
    const SE3d jump = predicted.X_BO.inverse() * X_BO;
    if (jump.translation().norm() > config_.restart_translation ||
        jump.rotation().log().norm() > config_.restart_rotation)
      samples_.clear(), ++restarts_;
  }
  samples_.push_back({t, X_BO});
  const double keep = std::max(config_.window, config_.rotation_window);
  while (samples_.size() > 2 && samples_.front().t < t - keep) samples_.pop_front();
  fit();
  return true;
}

template <class Value>
bool ObjectMotionFilter::fitLine(double window, const Value& value, Eigen::Vector3d& a,
                                 Eigen::Vector3d& b) const {
  const double t_n = samples_.back().t;
  double mean_tau = 0, n = 0;
  Eigen::Vector3d mean_y = Eigen::Vector3d::Zero();
  for (const Sample& s : samples_)
    if (s.t >= t_n - window) mean_tau += s.t - t_n, mean_y += value(s), ++n;
  if (n < config_.min_samples) return false;
  mean_tau /= n, mean_y /= n;
  double s_tt = 0;
  Eigen::Vector3d s_ty = Eigen::Vector3d::Zero();
  for (const Sample& s : samples_)
    if (s.t >= t_n - window) {
      const double d = s.t - t_n - mean_tau;
      s_tt += d * d, s_ty += d * (value(s) - mean_y);
    }
  if (s_tt <= 1e-12) return false;
  b = s_ty / s_tt, a = mean_y - b * mean_tau;
  return true;
}

void ObjectMotionFilter::fit() {
  const Sample& newest = samples_.back();
  a_p_ = newest.X_BO.translation(), a_r_.setZero(), b_p_.setZero(), b_r_.setZero();
  fitted_ = false;
  if (!config_.predict) return;
  // Least squares y ≈ a + b τ per coordinate, for the position and the rotation about the newest.
  const SO3d R_n_inverse = newest.X_BO.rotation().inverse();
  Eigen::Vector3d a_p, b_p, a_r, b_r;
  const bool position = fitLine(
      config_.window, [](const Sample& s) { return s.X_BO.translation(); }, a_p, b_p);
  const bool rotation = fitLine(
      config_.rotation_window, [&](const Sample& s) { return (s.X_BO.rotation() * R_n_inverse).log(); }, a_r,
      b_r);
  if (!position || !rotation) return;
  fitted_ = true;
  // A bounded velocity: the line through the fitted point at the newest time with that slope.
  const Eigen::Vector3d p_n = a_p, r_n = a_r;
  b_p_ = b_p.norm() > config_.max_speed ? Eigen::Vector3d(b_p * (config_.max_speed / b_p.norm())) : b_p;
  b_r_ = b_r.norm() > config_.max_angular_speed
             ? Eigen::Vector3d(b_r * (config_.max_angular_speed / b_r.norm()))
             : b_r;
  a_p_ = p_n, a_r_ = r_n;
}

ObjectMotion ObjectMotionFilter::predict(double t) const {
  require(!samples_.empty(), "ObjectMotionFilter::predict: no estimate yet");
  const Sample& newest = samples_.back();
  ObjectMotion m;
  if (!fitted_) {
    m.X_BO = newest.X_BO;
    return m;
  }
  const double tau = std::clamp(t - newest.t, -config_.window, config_.max_horizon);
  m.X_BO = SE3d(SO3d::exp(a_r_ + b_r_ * tau) * newest.X_BO.rotation(), a_p_ + b_p_ * tau);
  m.v_B = b_p_, m.w_B = b_r_;
  return m;
}

}  // namespace poseservo
