#include "poseservo/runtime/object_motion_filter.hpp"

#include <algorithm>
#include <cmath>

#include "poseservo/core/config.hpp"
#include "poseservo/core/error.hpp"

namespace poseservo {

void readConfig(ConfigMap& map, ObjectMotionFilterConfig& c) {
  map.field("predict", c.predict)
      .field("window", c.window)
      .field("min_samples", c.min_samples)
      .field("max_horizon", c.max_horizon)
      .field("max_speed", c.max_speed)
      .field("max_angular_speed", c.max_angular_speed)
      .field("restart_translation", c.restart_translation)
      .field("restart_rotation", c.restart_rotation);
}

ObjectMotionFilter::ObjectMotionFilter(ObjectMotionFilterConfig config) : config_(config) {
  require(config.window > 0 && config.min_samples >= 2 && config.max_horizon >= 0 && config.max_speed > 0 &&
              config.max_angular_speed > 0 && config.restart_translation > 0 && config.restart_rotation > 0,
          "ObjectMotionFilterConfig: window, max_speed, max_angular_speed, restart_translation and "
          "restart_rotation must be > 0, max_horizon >= 0 and min_samples >= 2; got window ",
          config.window, ", min_samples ", config.min_samples, ", max_horizon ", config.max_horizon,
          ", max_speed ", config.max_speed, ", max_angular_speed ", config.max_angular_speed,
          ", restart_translation ", config.restart_translation, ", restart_rotation ", config.restart_rotation);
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
  while (samples_.size() > 2 && samples_.front().t < t - config_.window) samples_.pop_front();
  fit();
  return true;
}

void ObjectMotionFilter::fit() {
  const Sample& newest = samples_.back();
  a_p_ = newest.X_BO.translation(), a_r_.setZero(), b_p_.setZero(), b_r_.setZero();
  fitted_ = config_.predict && int(samples_.size()) >= config_.min_samples;
  if (!fitted_) return;
  // Least squares y ≈ a + b τ per coordinate, centred on the mean time.
  const SO3d R_n_inverse = newest.X_BO.rotation().inverse();
  double mean_tau = 0;
  Eigen::Vector3d mean_p = Eigen::Vector3d::Zero(), mean_r = Eigen::Vector3d::Zero();
  std::vector<Eigen::Vector3d> r(samples_.size());
  for (std::size_t i = 0; i < samples_.size(); ++i) {
    r[i] = (samples_[i].X_BO.rotation() * R_n_inverse).log();
    mean_tau += samples_[i].t - newest.t, mean_p += samples_[i].X_BO.translation(), mean_r += r[i];
  }
  const double n = double(samples_.size());
  mean_tau /= n, mean_p /= n, mean_r /= n;
  double s_tt = 0;
  Eigen::Vector3d s_tp = Eigen::Vector3d::Zero(), s_tr = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < samples_.size(); ++i) {
    const double d = samples_[i].t - newest.t - mean_tau;
    s_tt += d * d, s_tp += d * (samples_[i].X_BO.translation() - mean_p), s_tr += d * (r[i] - mean_r);
  }
  if (s_tt <= 1e-12) return;
  b_p_ = s_tp / s_tt, b_r_ = s_tr / s_tt;
  if (b_p_.norm() > config_.max_speed) b_p_ *= config_.max_speed / b_p_.norm();
  if (b_r_.norm() > config_.max_angular_speed) b_r_ *= config_.max_angular_speed / b_r_.norm();
  a_p_ = mean_p - b_p_ * mean_tau, a_r_ = mean_r - b_r_ * mean_tau;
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
