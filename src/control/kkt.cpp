#include "poseservo/control/kkt.hpp"

#include <Eigen/SparseCore>
#ifdef POSESERVO_WITH_UMFPACK
#include <Eigen/UmfPackSupport>
#else
#include <Eigen/OrderingMethods>
#include <Eigen/SparseLU>
#endif

namespace poseservo::control {

KktStep solveKkt(ShootingProblem<double>& problem, const std::vector<Eigen::VectorXd>& xs,
                 double regularization) {
  using Triplet = Eigen::Triplet<double>;
  const int T = problem.T();
  const int ndx = problem.terminal().ndx(), nu = problem.terminal().nu();
  const int stride = ndx + nu;
  const int nz = T * stride + ndx;  // [dx_0, du_0, dx_1, du_1, ..., dx_T]
  const int nc = (T + 1) * ndx;     // dynamics constraints (and the initial state)
  auto ix = [&](int t) { return t * stride; };
  auto iu = [&](int t) { return t * stride + ndx; };
  std::vector<Triplet> entries;
  Eigen::VectorXd rhs = Eigen::VectorXd::Zero(nz + nc);
  auto addBlock = [&](int row, int col, const Eigen::MatrixXd& M, double sign = 1.0) {
    for (int c = 0; c < M.cols(); ++c)
      for (int r = 0; r < M.rows(); ++r)
        if (M(r, c) != 0.0) entries.emplace_back(row + r, col + c, sign * M(r, c));
  };
  auto addSymmetricCoupling = [&](int row, int col, const Eigen::MatrixXd& M, double sign) {
    addBlock(row, col, M, sign);
    addBlock(col, row, M.transpose(), sign);
  };
  // Cost Hessian and gradient.
  for (int t = 0; t < T; ++t) {
    const ActionData<double>& d = problem.runningData(t);
    addBlock(ix(t), ix(t), d.Lxx);
    addSymmetricCoupling(ix(t), iu(t), d.Lxu, 1.0);
    Eigen::MatrixXd Luu = d.Luu;
    Luu.diagonal().array() += regularization;
    addBlock(iu(t), iu(t), Luu);
    rhs.segment(ix(t), ndx) = -d.Lx;
    rhs.segment(iu(t), nu) = -d.Lu;
  }
  addBlock(ix(T), ix(T), problem.terminalData().Lxx);
  rhs.segment(ix(T), ndx) = -problem.terminalData().Lx;
  // Constraints A z = b, placed below (rows nz + ...) and, transposed, to the right.
  const Eigen::MatrixXd I = Eigen::MatrixXd::Identity(ndx, ndx);
  addSymmetricCoupling(nz, ix(0), I, 1.0);
  rhs.segment(nz, ndx) = problem.terminal().difference(xs[0], problem.x0());
  for (int t = 0; t < T; ++t) {
    ActionData<double>& d = problem.runningData(t);
    denseJacobians(d);
    const int row = nz + (t + 1) * ndx;
    addSymmetricCoupling(row, ix(t + 1), I, 1.0);
    addSymmetricCoupling(row, ix(t), d.Fx, -1.0);
    addSymmetricCoupling(row, iu(t), d.Fu, -1.0);
    rhs.segment(row, ndx) = problem.running(t).difference(xs[std::size_t(t + 1)], d.xnext);
  }
  Eigen::SparseMatrix<double> K(nz + nc, nz + nc);
  K.setFromTriplets(entries.begin(), entries.end());
  K.makeCompressed();

  KktStep step;
#ifdef POSESERVO_WITH_UMFPACK
  Eigen::UmfPackLU<Eigen::SparseMatrix<double>> lu;
#else
  Eigen::SparseLU<Eigen::SparseMatrix<double>, Eigen::COLAMDOrdering<int>> lu;
#endif
  lu.compute(K);
  if (lu.info() != Eigen::Success) return step;
  const Eigen::VectorXd z = lu.solve(rhs);
  if (lu.info() != Eigen::Success || !z.allFinite()) return step;
  for (int t = 0; t <= T; ++t) step.dxs.push_back(z.segment(ix(t), ndx));
  for (int t = 0; t < T; ++t) step.dus.push_back(z.segment(iu(t), nu));
  step.ok = true;
  return step;
}

}  // namespace poseservo::control
