#pragma once
/// A sparse reference solver for the multiple-shooting problem: the whole-horizon Gauss-Newton
/// KKT system, assembled as one sparse matrix and factorised by SuiteSparse's UMFPACK (or by
/// Eigen's SparseLU when built with POSESERVO_WITH_UMFPACK=OFF). Slower
/// than the Riccati recursion but independent of it: used to cross-check DDP/FDDP steps and as
/// the base for constrained solves.

#include <vector>

#include "poseservo/control/shooting_problem.hpp"

namespace poseservo::control {

struct KktStep {
  std::vector<Eigen::VectorXd> dxs;  ///< T + 1 state steps (tangent space)
  std::vector<Eigen::VectorXd> dus;  ///< T control steps
  bool ok = false;                   ///< false if the factorisation failed
};

/// Minimises the quadratic model  sum_t 1/2 [dx;du]^T L''_t [dx;du] + L'_t^T [dx;du]  (+ terminal)
/// subject to the linearised dynamics with gaps, dx_0 = x0 (-) xs_0 and
/// dx_{t+1} = Fx dx_t + Fu du_t + (f(xs_t, us_t) (-) xs_{t+1}).
/// `problem.calc` and `problem.calcDiff` must have been evaluated at (xs, us).
/// `regularization` is added to the diagonal of the control Hessians, as in the DDP solvers.
KktStep solveKkt(ShootingProblem<double>& problem, const std::vector<Eigen::VectorXd>& xs,
                 double regularization = 0.0);

}  // namespace poseservo::control
