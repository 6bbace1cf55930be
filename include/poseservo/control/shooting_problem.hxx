#pragma once
// Template bodies of shooting_problem.hpp.

#include "poseservo/core/error.hpp"

namespace poseservo::control {

template <class S>
ShootingProblem<S>::ShootingProblem(VectorX<S> x0, std::vector<std::unique_ptr<ActionModel<S>>> running,
                                    std::unique_ptr<ActionModel<S>> terminal)
    : running_(std::move(running)), terminal_(std::move(terminal)) {
  require(terminal_ != nullptr, "ShootingProblem: the terminal model is null");
  for (std::size_t t = 0; t < running_.size(); ++t) {
    require(running_[t] != nullptr, "ShootingProblem: running model ", t, " is null");
    require(running_[t]->nx() == terminal_->nx() && running_[t]->nu() == running_.front()->nu(),
            "ShootingProblem: running model ", t, " has other state/control sizes than the others");
    running_data_.push_back(running_[t]->createData());
  }
  terminal_data_ = terminal_->createData();
  zero_u_ = VectorX<S>::Zero(terminal_->nu());
  setX0(x0);
}

template <class S>
void ShootingProblem<S>::setX0(const VectorX<S>& x0) {
  require(x0.size() == terminal_->nx(), "ShootingProblem: x0 must have ", terminal_->nx(), " entries, got ", x0.size());
  require(x0.allFinite(), "ShootingProblem: x0 has NaN or infinite entries: ", x0.transpose());
  x0_ = x0;
}

template <class S>
S ShootingProblem<S>::calc(const std::vector<VectorX<S>>& xs, const std::vector<VectorX<S>>& us) {
  S cost = S(0);
  for (int t = 0; t < T(); ++t) {
    running_[std::size_t(t)]->calc(*running_data_[std::size_t(t)], xs[std::size_t(t)], us[std::size_t(t)]);
    cost += running_data_[std::size_t(t)]->cost;
  }
  terminal_->calc(*terminal_data_, xs.back(), zero_u_);
  return cost + terminal_data_->cost;
}

template <class S>
void ShootingProblem<S>::calcDiff(const std::vector<VectorX<S>>& xs, const std::vector<VectorX<S>>& us) {
  for (int t = 0; t < T(); ++t)
    running_[std::size_t(t)]->calcDiff(*running_data_[std::size_t(t)], xs[std::size_t(t)], us[std::size_t(t)]);
  terminal_->calcDiff(*terminal_data_, xs.back(), zero_u_);
}

template <class S>
std::vector<VectorX<S>> ShootingProblem<S>::rollout(const std::vector<VectorX<S>>& us) {
  std::vector<VectorX<S>> xs{x0_};
  for (int t = 0; t < T(); ++t) {
    running_[std::size_t(t)]->calc(*running_data_[std::size_t(t)], xs.back(), us[std::size_t(t)]);
    xs.push_back(running_data_[std::size_t(t)]->xnext);
  }
  return xs;
}

}  // namespace poseservo::control
