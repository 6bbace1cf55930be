#pragma once
// Template bodies of action.hpp.

#include "poseservo/core/error.hpp"

namespace poseservo::control {

template <class S>
ActionData<S>::ActionData(int nx, int ndx, int nu)
    : xnext(VectorX<S>::Zero(nx)),
      Fx(MatrixX<S>::Zero(ndx, ndx)),
      Fu(MatrixX<S>::Zero(ndx, nu)),
      Lx(VectorX<S>::Zero(ndx)),
      Lu(VectorX<S>::Zero(nu)),
      Lxx(MatrixX<S>::Zero(ndx, ndx)),
      Lxu(MatrixX<S>::Zero(ndx, nu)),
      Luu(MatrixX<S>::Zero(nu, nu)) {}

template <class S>
void denseJacobians(ActionData<S>& d) {
  if (d.dense_jacobians) return;
  const Eigen::Index nv = d.Ax.rows();
  const S dt = d.euler_dt, dt2 = dt * dt;
  d.Fx.topRows(nv) = dt2 * d.Ax;
  d.Fx.topRows(nv).diagonal().array() += S(1);
  d.Fx.block(0, nv, nv, nv).diagonal().array() += dt;
  d.Fx.bottomRows(nv) = dt * d.Ax;
  d.Fx.block(nv, nv, nv, nv).diagonal().array() += S(1);
  d.Fu.topRows(nv) = dt2 * d.Au;
  d.Fu.bottomRows(nv) = dt * d.Au;
  d.dense_jacobians = true;
}

template <class S>
ActionModelLQR<S>::ActionModelLQR(MatrixX<S> A_, MatrixX<S> B_, VectorX<S> c_, MatrixX<S> Q_, MatrixX<S> R_,
                                  MatrixX<S> N_, VectorX<S> q_, VectorX<S> r_)
    : ActionModel<S>(int(A_.rows()), int(A_.rows()), int(B_.cols())),
      A(std::move(A_)),
      B(std::move(B_)),
      Q(std::move(Q_)),
      R(std::move(R_)),
      N(std::move(N_)),
      c(std::move(c_)),
      q(std::move(q_)),
      r(std::move(r_)) {
  const auto n = A.rows(), m = B.cols();
  require(A.cols() == n && B.rows() == n && c.size() == n && Q.rows() == n && Q.cols() == n &&
              R.rows() == m && R.cols() == m && N.rows() == n && N.cols() == m && q.size() == n &&
              r.size() == m,
          "ActionModelLQR: inconsistent sizes (A ", A.rows(), "x", A.cols(), ", B ", B.rows(), "x", B.cols(),
          ")");
}

template <class S>
void ActionModelLQR<S>::calc(ActionData<S>& d, const VectorX<S>& x, const VectorX<S>& u) const {
  d.xnext = A * x + B * u + c;
  d.cost = S(0.5) * x.dot(Q * x) + S(0.5) * u.dot(R * u) + x.dot(N * u) + q.dot(x) + r.dot(u);
}

template <class S>
void ActionModelLQR<S>::calcDiff(ActionData<S>& d, const VectorX<S>& x, const VectorX<S>& u) const {
  d.Fx = A;
  d.Fu = B;
  d.Lx = Q * x + N * u + q;
  d.Lu = R * u + N.transpose() * x + r;
  d.Lxx = Q;
  d.Lxu = N;
  d.Luu = R;
}

}  // namespace poseservo::control
