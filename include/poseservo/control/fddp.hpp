#pragma once
/// Feasibility-driven DDP (Mastalli et al., ICRA 2020) on a ShootingProblem. With a feasible
/// initial guess (or once the gaps are closed) it is plain DDP. The feedback law of the first
/// knot, u = us[0] - K[0] (x (-) xs[0]), is what the 1 kHz Riccati controller applies.
///
/// solve() never throws on numerical trouble: it reports a status and keeps the best iterate.

#include <functional>
#include <string>
#include <vector>

#include <Eigen/Cholesky>

#include "poseservo/control/shooting_problem.hpp"

namespace poseservo {
class ConfigMap;
}

namespace poseservo::control {

struct FddpConfig {
  int max_iterations = 100;
  double stop_tolerance = 1e-9;  ///< on sum_t |Qu_t|^2, or see stop_on_expected_decrease
  /// The stopping test. false: sum_t |Qu_t|^2 < stop_tolerance on a feasible iterate, checked
  /// after the backward pass, before the step (Crocoddyl 1 and 2). true: the expected decrease
  /// of the full step just taken, |dg + dq / 2|, < stop_tolerance from a feasible iterate, checked
  /// after the step (Crocoddyl 3); it takes the step the first rule would skip, and stop() then
  /// reports that decrease.
  bool stop_on_expected_decrease = false;
  double gap_tolerance = 1e-9;  ///< feasibility threshold on the gaps
  double regularization_init = 1e-9;
  double regularization_min = 1e-9;
  double regularization_max = 1e9;
  double regularization_factor = 10.0;
  double accept_step = 0.1;           ///< accept when actual >= accept_step * expected decrease
  double accept_negative_step = 2.0;  ///< ... or, closing gaps, when the increase is bounded
  int line_search_steps = 10;         ///< step lengths 1, 1/2, ..., 2^-(n-1)
  /// Use the Euler structure of the knots' Jacobians (ActionData::euler_dt) in the backward
  /// pass: the same Q function with ~2.6x fewer multiplications than the dense products.
  bool exploit_structure = true;
  /// Box constraints on every control (e.g. the effort limits); empty = unconstrained. With
  /// them the solver is box-FDDP: each backward step solves a box QP by projected Newton
  /// (Tassa et al. 2014), the gains of clamped controls are zero and the rollout clamps.
  std::vector<double> control_lower;
  std::vector<double> control_upper;
};

/// YAML keys = field names.
void readConfig(ConfigMap& map, FddpConfig& config);

enum class SolverStatus {
  converged,             ///< stopping criterion met on a feasible trajectory
  max_iterations,        ///< the iteration budget ran out (the iterate is still the best one)
  regularization_limit,  ///< no descent direction even with maximal damping
  invalid_input,         ///< NaN/inf in x0, the warm start or a model evaluation
};
std::string toString(SolverStatus status);

template <class S>
struct IterationInfo {
  int iteration = 0;
  S cost = S(0);
  S stop = S(0);
  S step = S(0);
  S regularization = S(0);
  S gaps = S(0);
};

template <class S>
class SolverFDDP {
 public:
  explicit SolverFDDP(ShootingProblem<S>& problem, FddpConfig config = {});

  /// Solves from a warm start (empty: xs = x0 everywhere, us = 0). `feasible` declares that the
  /// warm start is a rollout of us from x0 (as after a shift), skipping the gap phase.
  SolverStatus solve(const std::vector<VectorX<S>>& init_xs = {}, const std::vector<VectorX<S>>& init_us = {},
                     int max_iterations = -1, bool feasible = false);

  const std::vector<VectorX<S>>& xs() const { return xs_; }
  const std::vector<VectorX<S>>& us() const { return us_; }
  /// Feedback gains: u_t = us_t - k_t - K_t (x (-) xs_t) at full step.
  const std::vector<MatrixX<S>>& K() const { return K_; }
  const std::vector<VectorX<S>>& k() const { return k_; }
  const std::vector<MatrixX<S>>& Vxx() const { return Vxx_; }
  const std::vector<VectorX<S>>& Vx() const { return Vx_; }
  S cost() const { return cost_; }
  S stop() const { return stop_; }
  int iterations() const { return iterations_; }
  bool isFeasible() const { return is_feasible_; }
  S regularization() const { return reg_; }
  /// Largest gap norm of the current iterate.
  S gapNorm() const;

  std::function<void(const IterationInfo<S>&)> callback;
  FddpConfig config;

  /// Evaluates the problem at (xs, us), its gaps, and one backward pass: afterwards k() and K()
  /// hold the search direction du_t = -k_t - K_t dx_t (the Newton step of the Gauss-Newton model
  /// when the regularisation is zero). False if Quu is not positive definite.
  bool computeDirection(const std::vector<VectorX<S>>& xs, const std::vector<VectorX<S>>& us);
  /// Gaps f_0 = x0 (-) xs_0, f_{t+1} = f(xs_t, us_t) (-) xs_{t+1} of the last evaluated iterate.
  const std::vector<VectorX<S>>& gaps() const { return fs_; }

 private:
  bool backwardPass();
  /// Knot i of the backward pass (fddp_backward.hxx): Q function, gains k_i, K_i, value
  /// function. N = nv and NU = nu at compile time (7, 7 for the Panda) or Eigen::Dynamic;
  /// with_structure: structured(knot i's data), which chose N.
  template <int N, int NU>
  bool backwardKnot(std::size_t i, bool with_structure);
  /// Whether knot data `d` has the Euler structure that structuredQ uses (and it is enabled).
  bool structured(const ActionData<S>& d) const;
  /// Qxx_, Qxu_, Quu_, Qx_, Qu_[i] from the knot's costs and the next knot's value function:
  /// through the Euler structure, or with the dense Fx, Fu products.
  template <int N, int NU>
  void structuredQ(const ActionData<S>& d, std::size_t i);
  void denseQ(ActionData<S>& d, std::size_t i);
  /// Vx_[i] and Qxx_ (before symmetrising) at a knot with clamped controls (after solveBoxQp).
  void boxedValue(std::size_t i);
  bool boxed() const { return lower_.size() > 0; }
  /// Box QP at knot i: min 1/2 d^T Quu d + Qu^T d, lower <= us_i + d <= upper; sets k_i, K_i.
  bool solveBoxQp(std::size_t i);
  /// Whether the unconstrained step -k_i keeps every control strictly inside the box: then the
  /// box QP's solution is that step with every control free, the unconstrained knot's k_i and K_i
  /// (what solveBoxQp would compute, without its workspaces: the common case of an MPC step).
  bool stepInsideBox(std::size_t i) const;
  static constexpr S box_tolerance = S(1e-12);  ///< a control this close to a bound is on it
  void clampControl(VectorX<S>& u) const;

  void computeGaps();
  void updateExpectedImprovement();
  S expectedImprovement(S alpha);
  S forwardPass(S alpha);  // returns cost of the trial
  bool allFinite() const;

  ShootingProblem<S>& problem_;
  std::vector<VectorX<S>> xs_, us_, xs_try_, us_try_, fs_, dx_;
  std::vector<VectorX<S>> k_, Vx_, Qu_, Quuk_;
  std::vector<MatrixX<S>> K_, Vxx_;
  MatrixX<S> FxTV_, FuTV_, Qxx_, Qxu_, Quu_;
  MatrixX<S> VG_, P_, W_, ATW_, C_, CA_, WB_;  ///< workspaces of the structured Q function
  VectorX<S> lower_, upper_;
  std::vector<std::vector<int>> free_;  // per knot: controls not clamped by the box
  VectorX<S> Qx_;
  VectorX<S> g_;                               ///< G^T Vx_next (structured Q function)
  MatrixX<S> Quu_factor_;                      ///< Cholesky factor of Quu (core/small_spd.hpp layout)
  MatrixX<S> KT_;                              ///< [K^T; k^T] workspace (ndx + 1 x nu)
  MatrixX<S> QxuK_;                            ///< Qxu K workspace (box-FDDP)
  VectorX<S> xnext_, dx_work_, Vdx_, u_zero_;  ///< forward pass and expected-improvement workspaces
  S cost_ = S(0), cost_try_ = S(0), stop_ = S(0), reg_ = S(0), dg_ = S(0), dq_ = S(0);
  int iterations_ = 0;
  bool is_feasible_ = false;
};

extern template class SolverFDDP<double>;

}  // namespace poseservo::control

#include "poseservo/control/fddp.hxx"
#include "poseservo/control/fddp_backward.hxx"
