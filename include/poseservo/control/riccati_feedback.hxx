#pragma once
// Template bodies of riccati_feedback.hpp.

#include "poseservo/core/error.hpp"

namespace poseservo::control {

template <class S>
RiccatiFeedback<S>::RiccatiFeedback(VectorX<S> effort_limit, Duration max_age)
    : effort_limit_(std::move(effort_limit)), max_age_(max_age) {
  require((effort_limit_.array() > S(0)).all(), "RiccatiFeedback: effort limits must be > 0");
  last_good_ = VectorX<S>::Zero(effort_limit_.size());
  dx_ = VectorX<S>::Zero(2 * effort_limit_.size());
}

template <class S>
FeedbackStatus RiccatiFeedback<S>::evaluate(const RiccatiCommand<S>& c, const VectorX<S>& x, Timestamp now,
                                            VectorX<S>& tau) {
  const auto n = effort_limit_.size();
  tau = last_good_;
  if (x.size() != 2 * n || !x.allFinite()) return FeedbackStatus::invalid_state;
  if (!c.valid() || c.tau0.size() != n || c.x0.size() != 2 * n || c.K0.cols() != 2 * n)
    return FeedbackStatus::invalid_command;
  if (now - c.stamp > max_age_) return FeedbackStatus::stale;
  dx_ = c.x0 - x;  // x0 (-) x for Euclidean joints
  tau = c.tau0;
  tau.noalias() += c.K0 * dx_;
  const bool saturated = ((tau.array().abs() > effort_limit_.array())).any();
  tau = tau.cwiseMax(-effort_limit_).cwiseMin(effort_limit_);
  last_good_ = tau;
  return saturated ? FeedbackStatus::saturated : FeedbackStatus::ok;
}

}  // namespace poseservo::control
