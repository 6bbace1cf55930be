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
  require(x0.size() == terminal_->nx(), "ShootingProblem: x0 must have ", terminal_->nx(), " entries, got ",
          x0.size());
  require(x0.allFinite(), "ShootingProblem: x0 has NaN or infinite entries: ", x0.transpose());
  x0_ = x0;
}

template <class S>
void ShootingProblem<S>::setThreads(int threads) {
  require(threads >= 1, "ShootingProblem: threads must be >= 1, got ", threads);
  if (threads == this->threads()) return;
  pool_ = threads > 1 ? std::make_unique<ForkJoinPool>(threads) : nullptr;
}

template <class S>
void ShootingProblem<S>::evaluateKnots(Evaluation what, const std::vector<VectorX<S>>& xs,
                                       const std::vector<VectorX<S>>& us) {
  const auto knot = [&](int t) {
    const bool terminal = t == T();
    ActionModel<S>& model = terminal ? *terminal_ : *running_[std::size_t(t)];
    ActionData<S>& data = terminal ? *terminal_data_ : *running_data_[std::size_t(t)];
    const VectorX<S>& u = terminal ? zero_u_ : us[std::size_t(t)];
    switch (what) {
      case Evaluation::value:
        model.calc(data, xs[std::size_t(t)], u);
        break;
      case Evaluation::derivatives:
        model.calcDiff(data, xs[std::size_t(t)], u);
        break;
      case Evaluation::both:
        model.calcWithDiff(data, xs[std::size_t(t)], u);
        break;
    }
  };
  if (pool_)
    pool_->run(T() + 1, knot);
  else
    for (int t = 0; t <= T(); ++t) knot(t);
}

template <class S>
S ShootingProblem<S>::calc(const std::vector<VectorX<S>>& xs, const std::vector<VectorX<S>>& us) {
  evaluateKnots(Evaluation::value, xs, us);
  return totalCost();
}

template <class S>
S ShootingProblem<S>::calcWithDiff(const std::vector<VectorX<S>>& xs, const std::vector<VectorX<S>>& us) {
  evaluateKnots(Evaluation::both, xs, us);
  return totalCost();
}

template <class S>
S ShootingProblem<S>::totalCost() const {
  S cost = S(0);
  for (int t = 0; t < T(); ++t) cost += running_data_[std::size_t(t)]->cost;
  return cost + terminal_data_->cost;
}

template <class S>
void ShootingProblem<S>::calcDiff(const std::vector<VectorX<S>>& xs, const std::vector<VectorX<S>>& us) {
  evaluateKnots(Evaluation::derivatives, xs, us);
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
