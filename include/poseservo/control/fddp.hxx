#pragma once
// Template bodies of fddp.hpp.

#include <cmath>

#include "poseservo/core/error.hpp"
#include "poseservo/core/small_spd.hpp"

namespace poseservo::control {

template <class S>
SolverFDDP<S>::SolverFDDP(ShootingProblem<S>& problem, FddpConfig cfg) : config(cfg), problem_(problem) {
  const int T = problem.T();
  const int ndx = problem.terminal().ndx(), nu = problem.terminal().nu();
  const VectorX<S> x0 = problem.x0();
  xs_.assign(std::size_t(T + 1), x0);
  xs_try_ = xs_;
  us_.assign(std::size_t(T), VectorX<S>::Zero(nu));
  us_try_ = us_;
  fs_.assign(std::size_t(T + 1), VectorX<S>::Zero(ndx));
  dx_ = fs_;
  Vx_ = fs_;
  Vxx_.assign(std::size_t(T + 1), MatrixX<S>::Zero(ndx, ndx));
  k_.assign(std::size_t(T), VectorX<S>::Zero(nu));
  Qu_ = k_;
  Quuk_ = k_;
  K_.assign(std::size_t(T), MatrixX<S>::Zero(nu, ndx));
  FxTV_ = MatrixX<S>::Zero(ndx, ndx);
  FuTV_ = MatrixX<S>::Zero(nu, ndx);
  Qxx_ = MatrixX<S>::Zero(ndx, ndx);
  Qxu_ = MatrixX<S>::Zero(ndx, nu);
  Quu_ = MatrixX<S>::Zero(nu, nu);
  Quu_factor_ = MatrixX<S>::Zero(nu, nu);
  KT_ = MatrixX<S>::Zero(ndx + 1, nu);  // K^T and k^T
  const int n = ndx / 2;
  VG_ = MatrixX<S>::Zero(ndx, n);
  P_ = VG_;
  C_ = VG_;
  ATW_ = VG_;
  W_ = MatrixX<S>::Zero(n, n);
  CA_ = MatrixX<S>::Zero(ndx, ndx);
  WB_ = MatrixX<S>::Zero(n, nu);
  g_ = VectorX<S>::Zero(n);
  Qx_ = VectorX<S>::Zero(ndx);
  QxuK_ = MatrixX<S>::Zero(ndx, ndx);
  xnext_ = x0;
  dx_work_ = VectorX<S>::Zero(ndx);
  Vdx_ = VectorX<S>::Zero(ndx);
  u_zero_ = VectorX<S>::Zero(nu);
  require(config.control_lower.size() == config.control_upper.size() &&
              (config.control_lower.empty() || int(config.control_lower.size()) == nu),
          "SolverFDDP: control_lower and control_upper must both be empty or have ", nu, " entries");
  if (!config.control_lower.empty()) {
    lower_ = Eigen::Map<const Eigen::VectorXd>(config.control_lower.data(), nu).template cast<S>();
    upper_ = Eigen::Map<const Eigen::VectorXd>(config.control_upper.data(), nu).template cast<S>();
    require((lower_.array() <= upper_.array()).all(), "SolverFDDP: control_lower must be <= control_upper");
  }
  free_.assign(std::size_t(T), std::vector<int>());
  reg_ = S(config.regularization_init);
}

inline std::string toString(SolverStatus status) {
  switch (status) {
    case SolverStatus::converged:
      return "converged";
    case SolverStatus::max_iterations:
      return "max_iterations";
    case SolverStatus::regularization_limit:
      return "regularization_limit";
    case SolverStatus::invalid_input:
      return "invalid_input";
  }
  return "?";
}

template <class S>
S SolverFDDP<S>::gapNorm() const {
  S g = S(0);
  for (const auto& f : fs_) g = std::max(g, S(f.template lpNorm<Eigen::Infinity>()));
  return g;
}

template <class S>
bool SolverFDDP<S>::allFinite() const {
  for (const auto& x : xs_)
    if (!x.allFinite()) return false;
  for (const auto& u : us_)
    if (!u.allFinite()) return false;
  return std::isfinite(double(cost_));
}

template <class S>
void SolverFDDP<S>::computeGaps() {
  problem_.terminal().difference(xs_[0], problem_.x0(), fs_[0]);
  for (int t = 0; t < problem_.T(); ++t)
    problem_.running(t).difference(xs_[std::size_t(t + 1)], problem_.runningData(t).xnext,
                                   fs_[std::size_t(t + 1)]);
}

template <class S>
bool SolverFDDP<S>::computeDirection(const std::vector<VectorX<S>>& xs, const std::vector<VectorX<S>>& us) {
  xs_ = xs;
  us_ = us;
  is_feasible_ = false;
  reg_ = S(config.regularization_init);
  cost_ = problem_.calcWithDiff(xs_, us_);
  computeGaps();
  return backwardPass();
}

template <class S>
void SolverFDDP<S>::clampControl(VectorX<S>& u) const {
  if (boxed()) u = u.cwiseMax(lower_).cwiseMin(upper_);
}

template <class S>
bool SolverFDDP<S>::stepInsideBox(std::size_t i) const {
  for (Eigen::Index j = 0; j < k_[i].size(); ++j) {
    const S d = -k_[i](j), lo = lower_(j) - us_[i](j), hi = upper_(j) - us_[i](j);
    if (!(d > lo + box_tolerance && d < hi - box_tolerance)) return false;
  }
  return true;
}

template <class S>
bool SolverFDDP<S>::solveBoxQp(std::size_t i) {
  const int nu = int(Qu_[i].size());
  const VectorX<S> lo = lower_ - us_[i], hi = upper_ - us_[i];
  const auto objective = [&](const VectorX<S>& d) { return S(0.5) * d.dot(Quu_ * d) + Qu_[i].dot(d); };
  VectorX<S> d = (-k_[i]).cwiseMax(lo).cwiseMin(hi);  // start from the clamped unconstrained step
  std::vector<int>& free = free_[i];
  std::vector<int> clamped;
  const S eps = box_tolerance;
  for (int iteration = 0; iteration < 50; ++iteration) {
    const VectorX<S> g = Qu_[i] + Quu_ * d;
    free.clear();
    clamped.clear();
    for (int j = 0; j < nu; ++j) {
      const bool at_lower = d(j) <= lo(j) + eps && g(j) > S(0);
      const bool at_upper = d(j) >= hi(j) - eps && g(j) < S(0);
      (at_lower || at_upper ? clamped : free).push_back(j);
    }
    if (free.empty()) break;
    const MatrixX<S> H = Quu_(free, free);
    Eigen::LLT<MatrixX<S>> llt(H);
    if (llt.info() != Eigen::Success) return false;
    VectorX<S> rhs = Qu_[i](free);
    if (!clamped.empty()) rhs.noalias() += Quu_(free, clamped) * d(clamped);
    VectorX<S> target = d;
    target(free) = -llt.solve(rhs);
    // Projected line search along the Newton direction of the free controls.
    const VectorX<S> direction = target - d;
    if (direction.norm() < eps) break;
    const S f0 = objective(d);
    S alpha = S(1);
    VectorX<S> candidate = d;
    for (; alpha > S(1e-10); alpha *= S(0.5)) {
      candidate = (d + alpha * direction).cwiseMax(lo).cwiseMin(hi);
      if (objective(candidate) <= f0 + S(0.1) * g.dot(candidate - d)) break;
    }
    const S moved = (candidate - d).norm();
    d = candidate;
    if (moved < eps) break;
  }
  // Gains act on the controls that are free at the solution.
  const VectorX<S> g = Qu_[i] + Quu_ * d;
  free.clear();
  for (int j = 0; j < nu; ++j)
    if (!((d(j) <= lo(j) + eps && g(j) > S(0)) || (d(j) >= hi(j) - eps && g(j) < S(0)))) free.push_back(j);
  k_[i] = -d;
  K_[i].setZero();
  if (!free.empty()) {
    Eigen::LLT<MatrixX<S>> llt(Quu_(free, free));
    if (llt.info() != Eigen::Success) return false;
    const MatrixX<S> gains = llt.solve(MatrixX<S>(Qxu_(Eigen::all, free).transpose()));
    K_[i](free, Eigen::all) = gains;
  }
  return true;
}

template <class S>
void SolverFDDP<S>::updateExpectedImprovement() {
  dg_ = S(0);
  dq_ = S(0);
  if (!is_feasible_) {
    dg_ -= Vx_.back().dot(fs_.back());
    Vdx_.noalias() = Vxx_.back() * fs_.back();
    dq_ += fs_.back().dot(Vdx_);
  }
  for (int t = 0; t < problem_.T(); ++t) {
    const auto i = std::size_t(t);
    dg_ += Qu_[i].dot(k_[i]);
    dq_ -= k_[i].dot(Quuk_[i]);
    if (!is_feasible_) {
      dg_ -= Vx_[i].dot(fs_[i]);
      Vdx_.noalias() = Vxx_[i] * fs_[i];
      dq_ += fs_[i].dot(Vdx_);
    }
  }
}

template <class S>
S SolverFDDP<S>::expectedImprovement(S alpha) {
  S dv = S(0);
  if (!is_feasible_) {
    for (int t = 0; t <= problem_.T(); ++t) {
      const auto i = std::size_t(t);
      problem_.terminal().difference(xs_[i], xs_try_[i], dx_[i]);
      Vdx_.noalias() = Vxx_[i] * dx_[i];
      dv -= fs_[i].dot(Vdx_);
    }
  }
  const S d0 = dg_ + dv, d1 = dq_ - S(2) * dv;
  return alpha * (d0 + S(0.5) * alpha * d1);
}

namespace detail {
/// u -= K dx; the Panda's 7 x 14 gain on fixed sizes (Eigen's matrix-vector dispatch cost more
/// than its 98 multiply-adds: 1 % of an iteration).
template <class S>
void subtractFeedback(const MatrixX<S>& K, const VectorX<S>& dx, VectorX<S>& u) {
  if (K.rows() == 7 && K.cols() == 14) {
    Eigen::Map<Eigen::Matrix<S, 7, 1>>(u.data()).noalias() -=
        Eigen::Map<const Eigen::Matrix<S, 7, 14>>(K.data()).lazyProduct(
            Eigen::Map<const Eigen::Matrix<S, 14, 1>>(dx.data()));
  } else {
    u.noalias() -= K * dx;
  }
}
}  // namespace detail

template <class S>
S SolverFDDP<S>::forwardPass(S alpha) {
  S cost = S(0);
  // Workspaces only (xnext_, dx_work_, u_zero_): a forward pass allocates nothing.
  xnext_ = problem_.x0();
  const int T = problem_.T();
  const bool on_the_rollout = is_feasible_ || alpha == S(1);
  for (int t = 0; t < T; ++t) {
    const auto i = std::size_t(t);
    ActionModel<S>& m = problem_.running(t);
    if (on_the_rollout) {
      xs_try_[i] = xnext_;
    } else {
      dx_work_ = fs_[i] * (alpha - S(1));
      m.integrate(xnext_, dx_work_, xs_try_[i]);
    }
    m.difference(xs_[i], xs_try_[i], dx_work_);
    us_try_[i] = us_[i] - alpha * k_[i];
    detail::subtractFeedback(K_[i], dx_work_, us_try_[i]);
    clampControl(us_try_[i]);
    ActionData<S>& d = problem_.runningData(t);
    m.calc(d, xs_try_[i], us_try_[i]);
    xnext_ = d.xnext;
    cost += d.cost;
    if (!std::isfinite(double(cost)) || !xnext_.allFinite()) return S(INFINITY);
  }
  ActionModel<S>& mT = problem_.terminal();
  if (on_the_rollout) {
    xs_try_.back() = xnext_;
  } else {
    dx_work_ = fs_.back() * (alpha - S(1));
    mT.integrate(xnext_, dx_work_, xs_try_.back());
  }
  mT.calc(problem_.terminalData(), xs_try_.back(), u_zero_);
  cost += problem_.terminalData().cost;
  return std::isfinite(double(cost)) ? cost : S(INFINITY);
}

template <class S>
SolverStatus SolverFDDP<S>::solve(const std::vector<VectorX<S>>& init_xs,
                                  const std::vector<VectorX<S>>& init_us, int max_iterations, bool feasible) {
  const int T = problem_.T();
  const int nu = problem_.terminal().nu();
  // Warm start (checked: a bad one is a status, not an exception).
  if (!init_xs.empty() && int(init_xs.size()) != T + 1) return SolverStatus::invalid_input;
  if (!init_us.empty() && int(init_us.size()) != T) return SolverStatus::invalid_input;
  for (int t = 0; t <= T; ++t) {
    xs_[std::size_t(t)] = init_xs.empty() ? problem_.x0() : init_xs[std::size_t(t)];
    if (xs_[std::size_t(t)].size() != problem_.x0().size()) return SolverStatus::invalid_input;
  }
  for (int t = 0; t < T; ++t) {
    if (init_us.empty())
      us_[std::size_t(t)].setZero(nu);
    else
      us_[std::size_t(t)] = init_us[std::size_t(t)];
    if (us_[std::size_t(t)].size() != nu) return SolverStatus::invalid_input;
    clampControl(us_[std::size_t(t)]);
  }
  if (!problem_.x0().allFinite()) return SolverStatus::invalid_input;
  is_feasible_ = feasible;
  reg_ = S(config.regularization_init);
  const int budget = max_iterations >= 0 ? max_iterations : config.max_iterations;
  // The first iteration's values and derivatives in one evaluation of the knots.
  cost_ = budget > 0 ? problem_.calcWithDiff(xs_, us_) : problem_.calc(xs_, us_);
  if (!allFinite()) return SolverStatus::invalid_input;
  bool recalc = true;
  for (iterations_ = 0; iterations_ < budget; ++iterations_) {
    if (recalc) {
      if (iterations_ > 0) problem_.calcDiff(xs_, us_);
      computeGaps();
      if (!is_feasible_ && gapNorm() < S(config.gap_tolerance)) is_feasible_ = true;
    }
    while (!backwardPass()) {
      reg_ = std::min(S(config.regularization_max), reg_ * S(config.regularization_factor));
      if (reg_ >= S(config.regularization_max)) return SolverStatus::regularization_limit;
    }
    updateExpectedImprovement();
    const bool was_feasible = is_feasible_;
    if (!config.stop_on_expected_decrease && is_feasible_ && stop_ < S(config.stop_tolerance))
      return SolverStatus::converged;

    S alpha = S(1);
    bool accepted = false;
    for (int ls = 0; ls < config.line_search_steps; ++ls, alpha *= S(0.5)) {
      cost_try_ = forwardPass(alpha);
      if (!std::isfinite(double(cost_try_))) continue;
      const S dV = cost_ - cost_try_;
      const S dV_expected = expectedImprovement(alpha);
      const bool accept = dV_expected >= S(0) ? (std::abs(dg_) < S(config.stop_tolerance) ||
                                                 dV > S(config.accept_step) * dV_expected)
                                              : dV > S(config.accept_negative_step) * dV_expected;
      if (accept) {
        accepted = true;
        xs_.swap(xs_try_);
        us_.swap(us_try_);
        cost_ = cost_try_;
        is_feasible_ = is_feasible_ || alpha == S(1);
        break;
      }
    }
    // After an accepted step the knot datas already hold calc() at the new iterate; after a
    // rejected one they hold the last trial and must be re-evaluated.
    if (accepted && alpha > S(0.5))
      reg_ = std::max(S(config.regularization_min), reg_ / S(config.regularization_factor));
    if (!accepted) problem_.calc(xs_, us_);
    if (!accepted || alpha <= S(0.01)) {
      reg_ = std::min(S(config.regularization_max), reg_ * S(config.regularization_factor));
      if (reg_ >= S(config.regularization_max)) return SolverStatus::regularization_limit;
    }
    recalc = true;
    if (config.stop_on_expected_decrease) stop_ = std::abs(dg_ + S(0.5) * dq_);
    if (callback) callback({iterations_ + 1, cost_, stop_, accepted ? alpha : S(0), reg_, gapNorm()});
    if (config.stop_on_expected_decrease && was_feasible && stop_ < S(config.stop_tolerance)) {
      ++iterations_;
      return SolverStatus::converged;
    }
  }
  return SolverStatus::max_iterations;
}

}  // namespace poseservo::control
