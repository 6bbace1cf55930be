#pragma once
/// A multiple-shooting optimal control problem: initial state x0, T running action models and a
/// terminal model, with one data per knot. Decision variables xs (T+1) and us (T).

#include <memory>
#include <vector>

#include "poseservo/control/action.hpp"
#include "poseservo/core/fork_join.hpp"

namespace poseservo::control {

template <class S>
class ShootingProblem {
 public:
  ShootingProblem(VectorX<S> x0, std::vector<std::unique_ptr<ActionModel<S>>> running,
                  std::unique_ptr<ActionModel<S>> terminal);

  int T() const { return int(running_.size()); }
  const VectorX<S>& x0() const { return x0_; }
  /// Throws InvalidArgument if x0 has the wrong size or is not finite.
  void setX0(const VectorX<S>& x0);

  /// Threads for calc() and calcDiff() (the knots are independent; 1 = this thread only).
  /// Results are the same for any count: each knot writes only its own data and the costs are
  /// summed in knot order.
  void setThreads(int threads);
  int threads() const { return pool_ ? pool_->threads() : 1; }

  /// Total cost; fills every knot's xnext and cost.
  S calc(const std::vector<VectorX<S>>& xs, const std::vector<VectorX<S>>& us);
  /// Derivatives at every knot (after calc at the same trajectory).
  void calcDiff(const std::vector<VectorX<S>>& xs, const std::vector<VectorX<S>>& us);
  /// calc and calcDiff together (each knot's calcWithDiff); returns the total cost.
  S calcWithDiff(const std::vector<VectorX<S>>& xs, const std::vector<VectorX<S>>& us);
  /// The states reached from x0 by applying us.
  std::vector<VectorX<S>> rollout(const std::vector<VectorX<S>>& us);

  ActionModel<S>& running(int t) { return *running_[std::size_t(t)]; }
  const ActionModel<S>& running(int t) const { return *running_[std::size_t(t)]; }
  ActionModel<S>& terminal() { return *terminal_; }
  const ActionModel<S>& terminal() const { return *terminal_; }
  ActionData<S>& runningData(int t) { return *running_data_[std::size_t(t)]; }
  ActionData<S>& terminalData() { return *terminal_data_; }

 private:
  /// calc (or calcDiff) of every knot, on the pool's threads when there is one.
  enum class Evaluation { value, derivatives, both };
  void evaluateKnots(Evaluation what, const std::vector<VectorX<S>>& xs, const std::vector<VectorX<S>>& us);
  S totalCost() const;

  VectorX<S> x0_;
  std::vector<std::unique_ptr<ActionModel<S>>> running_;
  std::unique_ptr<ActionModel<S>> terminal_;
  std::vector<std::unique_ptr<ActionData<S>>> running_data_;
  std::unique_ptr<ActionData<S>> terminal_data_;
  VectorX<S> zero_u_;
  std::unique_ptr<ForkJoinPool> pool_;
};

extern template class ShootingProblem<double>;

}  // namespace poseservo::control

#include "poseservo/control/shooting_problem.hxx"
