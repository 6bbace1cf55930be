#pragma once
// Template bodies of fddp.hpp: the backward pass.
//
// At knot t, with V', v' the next knot's value Hessian and gradient (and the gap f_t when the
// iterate is infeasible):
//   Qxx = Lxx + Fx^T V' Fx,  Qxu = Lxu + Fx^T V' Fu,  Quu = Luu + Fu^T V' Fu + reg I,
//   Qx = Lx + Fx^T v',       Qu = Lu + Fu^T v',
//   k = Quu^-1 Qu,  K = Quu^-1 Qxu^T,
//   V = Qxx - Qxu K (symmetrised) + reg I,  v = Qx - K^T Qu (+ V f_t when infeasible).
// With the Euler structure Fx = E + G A, Fu = G B (E = [I, dt I; 0, I], G = [dt^2 I; dt I],
// A = Ax, B = Au, action.hpp), with P = E^T V' G, W = G^T V' G, C = P + A^T W / 2, g = G^T v':
//   Fx^T V' Fx = E^T V' E + C A + (C A)^T,  Fx^T V' Fu = (P + A^T W) B,  Fu^T V' Fu = B^T W B,
//   Fx^T v' = E^T v' + A^T g,  Fu^T v' = B^T g.
// E and G are identity blocks, so their products are sums of blocks of V'; what is left are the
// products with the nv-row A and B (3.4 k instead of 8.9 k multiply-adds for the Panda).
//
// The knot step is written once over compile-time sizes N = nv and NU = nu: the workspaces are
// mapped as N- and 2N-sized matrices. For the Panda (N = NU = 7) the products are then
// coefficient-based, with the loops known to the compiler; Eigen::Dynamic serves every other
// size through Eigen's blocked products.

#include <cmath>

#include <Eigen/Core>

#include "poseservo/core/small_spd.hpp"

namespace poseservo::control {

namespace detail {
template <int N>
constexpr int twice() {
  return N == Eigen::Dynamic ? Eigen::Dynamic : 2 * N;
}
/// a * b, coefficient-based when the sizes are fixed (Eigen would choose its blocked product
/// for a 14 x 7 by 7 x 14 product, with packing that costs more than the arithmetic).
template <bool fixed, class A, class B>
auto times(const A& a, const B& b) {
  if constexpr (fixed)
    return a.lazyProduct(b);
  else
    return a * b;
}
}  // namespace detail

template <class S>
bool SolverFDDP<S>::backwardPass() {
  const int T = problem_.T();
  ActionData<S>& dT = problem_.terminalData();
  Vxx_.back() = dT.Lxx;
  Vxx_.back().diagonal().array() += reg_;
  Vx_.back() = dT.Lx;
  if (!is_feasible_) Vx_.back().noalias() += Vxx_.back() * fs_.back();
  stop_ = S(0);
  for (int t = T - 1; t >= 0; --t) {
    const auto i = std::size_t(t);
    const ActionData<S>& d = problem_.runningData(t);
    const bool with_structure = structured(d);
    const bool seven = with_structure && d.Ax.rows() == 7 && d.Au.cols() == 7;
    if (!(seven ? backwardKnot<7, 7>(i, true)
                : backwardKnot<Eigen::Dynamic, Eigen::Dynamic>(i, with_structure)))
      return false;
  }
  return true;
}

template <class S>
bool SolverFDDP<S>::structured(const ActionData<S>& d) const {
  const Eigen::Index ndx = d.Fx.rows(), n = ndx / 2;
  return config.exploit_structure && d.euler_dt > S(0) && d.Ax.rows() == n && 2 * n == ndx;
}

template <class S>
template <int N, int NU>
bool SolverFDDP<S>::backwardKnot(std::size_t i, bool with_structure) {
  constexpr int NX = detail::twice<N>();
  constexpr bool fixed = N != Eigen::Dynamic && NU != Eigen::Dynamic;
  using detail::times;
  ActionData<S>& d = problem_.runningData(int(i));
  const Eigen::Index ndx = d.Fx.rows(), nu = d.Fu.cols();
  // Preallocated workspaces, mapped: the backward pass allocates nothing.
  Eigen::Map<Eigen::Matrix<S, NX, NX>> Qxx(Qxx_.data(), ndx, ndx);
  Eigen::Map<Eigen::Matrix<S, NX, NU>> Qxu(Qxu_.data(), ndx, nu);
  Eigen::Map<Eigen::Matrix<S, NU, NU>> Quu(Quu_.data(), nu, nu), L(Quu_factor_.data(), nu, nu);
  Eigen::Map<Eigen::Matrix<S, NX, 1>> Qx(Qx_.data(), ndx), Vx(Vx_[i].data(), ndx);
  Eigen::Map<Eigen::Matrix<S, NU, 1>> Qu(Qu_[i].data(), nu), k(k_[i].data(), nu);
  if (with_structure)
    structuredQ<N, NU>(d, i);
  else
    denseQ(d, i);
  Quu.diagonal().array() += reg_;
  if (!spd::factor(Quu, L)) return false;
  Eigen::Map<Eigen::Matrix<S, NX, NX>> Vxx(Vxx_[i].data(), ndx, ndx);
  const bool box = boxed();
  if (box) {  // the box test needs the unconstrained step first
    k = Qu;
    spd::solveInPlace(L, k);
  }
  if (box && !stepInsideBox(i)) {
    if (!solveBoxQp(i)) return false;
    boxedValue(i);
    Vxx = S(0.5) * (Qxx + Qxx.transpose());
  } else {
    // [Qxu; Qu^T] through both halves of the right solve, by contiguous columns. With
    // Y = Qxu L^-T (Quu = L L^T): Qxu K = Y Y^T, symmetric, so only its lower triangle is formed
    // (half the multiplications of the product), K^T = Y L^-1, and the last row gives
    // k^T = Qu^T Quu^-1 without a solve of its own.
    constexpr int NX1 = fixed ? NX + 1 : Eigen::Dynamic;
    Eigen::Map<Eigen::Matrix<S, NX1, NU>> KTk(KT_.data(), ndx + 1, nu);
    auto KT = KTk.template topRows<NX>(ndx);
    Eigen::Map<Eigen::Matrix<S, NU, NX>> K(K_[i].data(), nu, ndx);
    Eigen::Map<Eigen::Matrix<S, NU, 1>> Quuk(Quuk_[i].data(), nu);
    KT = Qxu;
    KTk.row(ndx) = Qu.transpose();
    spd::solveRightTransposedInPlace(L, KTk);
    spd::subtractLowerGram(KT, Qxx);
    spd::solveRightLowerInPlace(L, KTk);
    if (!box) k = KTk.row(ndx).transpose();
    K = KT.transpose();
    Quuk = Qu;  // Quu k, with Quu as factored (its regularisation included)
    Vx = Qx;
    Vx.noalias() -= times<fixed>(KT, Qu);
    stop_ += Qu.squaredNorm();
    Vxx = Qxx.template selfadjointView<Eigen::Lower>();
  }
  Vxx.diagonal().array() += reg_;
  if (!is_feasible_)
    Vx.noalias() += times<fixed>(Vxx, Eigen::Map<const Eigen::Matrix<S, NX, 1>>(fs_[i].data(), ndx));
  // Finite iff the sum is: NaN and infinities propagate through it (inf - inf is NaN), and a sum of
  // finite entries overflows only beyond 1e308, far past any usable value function. One
  // vectorised reduction instead of a test and branch per entry (allFinite): 0.5 % of an iteration.
  return std::isfinite(double(Vx.sum() + Vxx.sum()));
}

template <class S>
template <int N, int NU>
void SolverFDDP<S>::structuredQ(const ActionData<S>& d, std::size_t i) {
  constexpr int NX = detail::twice<N>();
  constexpr bool fixed = N != Eigen::Dynamic && NU != Eigen::Dynamic;
  using detail::times;
  using MatN = Eigen::Matrix<S, N, N>;
  using MatXN = Eigen::Matrix<S, NX, N>;
  const Eigen::Index ndx = d.Fx.rows(), n = ndx / 2, nu = d.Fu.cols();
  const S dt = d.euler_dt, dt2 = dt * dt;
  Eigen::Map<const Eigen::Matrix<S, NX, NX>> V(Vxx_[i + 1].data(), ndx, ndx);
  Eigen::Map<const Eigen::Matrix<S, NX, 1>> v(Vx_[i + 1].data(), ndx);
  Eigen::Map<const Eigen::Matrix<S, N, NX>> A(d.Ax.data(), n, ndx);
  Eigen::Map<const Eigen::Matrix<S, N, NU>> B(d.Au.data(), n, nu);
  Eigen::Map<Eigen::Matrix<S, NX, NX>> Qxx(Qxx_.data(), ndx, ndx), CA(CA_.data(), ndx, ndx);
  Eigen::Map<Eigen::Matrix<S, NX, NU>> Qxu(Qxu_.data(), ndx, nu);
  Eigen::Map<Eigen::Matrix<S, NU, NU>> Quu(Quu_.data(), nu, nu);
  Eigen::Map<Eigen::Matrix<S, NX, 1>> Qx(Qx_.data(), ndx);
  Eigen::Map<Eigen::Matrix<S, NU, 1>> Qu(Qu_[i].data(), nu);
  Eigen::Map<MatXN> VG(VG_.data(), ndx, n), P(P_.data(), ndx, n), C(C_.data(), ndx, n),
      ATW(ATW_.data(), ndx, n);
  Eigen::Map<MatN> W(W_.data(), n, n);
  Eigen::Map<Eigen::Matrix<S, N, NU>> WB(WB_.data(), n, nu);
  Eigen::Map<Eigen::Matrix<S, N, 1>> g(g_.data(), n);
  const auto top = [n](auto& M) { return M.template topRows<N>(n); };
  const auto bottom = [n](auto& M) { return M.template bottomRows<N>(n); };
  const auto block = [n](auto& M, Eigen::Index r, Eigen::Index c) {
    return M.template block<N, N>(r * n, c * n, n, n);
  };
  Qxx = Eigen::Map<const Eigen::Matrix<S, NX, NX>>(d.Lxx.data(), ndx, ndx);
  Qxu = Eigen::Map<const Eigen::Matrix<S, NX, NU>>(d.Lxu.data(), ndx, nu);
  Quu = Eigen::Map<const Eigen::Matrix<S, NU, NU>>(d.Luu.data(), nu, nu);
  VG = dt2 * V.template leftCols<N>(n) + dt * V.template rightCols<N>(n);  // V G (ndx x n)
  top(P) = top(VG);                                                        // E^T V G
  bottom(P) = dt * top(VG) + bottom(VG);
  W = dt2 * top(VG) + dt * bottom(VG);  // G^T V G
  // E^T V E, block by block (V symmetric): [V11, V11 dt + V12; ., dt^2 V11 + dt (V12 + V21) + V22].
  block(Qxx, 0, 0) += block(V, 0, 0);
  block(Qxx, 0, 1) += dt * block(V, 0, 0) + block(V, 0, 1);
  block(Qxx, 1, 0) += dt * block(V, 0, 0) + block(V, 1, 0);
  block(Qxx, 1, 1) += dt2 * block(V, 0, 0) + dt * (block(V, 0, 1) + block(V, 1, 0)) + block(V, 1, 1);
  ATW.noalias() = times<fixed>(A.transpose(), W);
  C = P + S(0.5) * ATW;
  CA.noalias() = times<fixed>(C, A);
  Qxx += CA + CA.transpose();
  C = P + ATW;
  Qxu.noalias() += times<fixed>(C, B);
  WB.noalias() = times<fixed>(W, B);
  Quu.noalias() += times<fixed>(B.transpose(), WB);
  // Gradients: g = G^T v', Fx^T v' = E^T v' + A^T g, Fu^T v' = B^T g.
  g = dt2 * v.template segment<N>(0, n) + dt * v.template segment<N>(n, n);
  Qx = Eigen::Map<const Eigen::Matrix<S, NX, 1>>(d.Lx.data(), ndx);
  Qx.template segment<N>(0, n) += v.template segment<N>(0, n);
  Qx.template segment<N>(n, n) += dt * v.template segment<N>(0, n) + v.template segment<N>(n, n);
  Qx.noalias() += times<fixed>(A.transpose(), g);
  Qu = Eigen::Map<const Eigen::Matrix<S, NU, 1>>(d.Lu.data(), nu);
  Qu.noalias() += times<fixed>(B.transpose(), g);
}

template <class S>
void SolverFDDP<S>::denseQ(ActionData<S>& d, std::size_t i) {
  denseJacobians(d);
  const MatrixX<S>& V = Vxx_[i + 1];
  const VectorX<S>& v = Vx_[i + 1];
  Qxx_ = d.Lxx;
  Qxu_ = d.Lxu;
  Quu_ = d.Luu;
  FxTV_.noalias() = d.Fx.transpose() * V;
  FuTV_.noalias() = d.Fu.transpose() * V;
  Qxx_.noalias() += FxTV_ * d.Fx;
  Qxu_.noalias() += FxTV_ * d.Fu;
  Quu_.noalias() += FuTV_ * d.Fu;
  Qx_ = d.Lx;
  Qx_.noalias() += d.Fx.transpose() * v;
  Qu_[i] = d.Lu;
  Qu_[i].noalias() += d.Fu.transpose() * v;
}

template <class S>
void SolverFDDP<S>::boxedValue(std::size_t i) {
  // With clamped controls the value function is the Q function at du = -k - K dx.
  Quuk_[i].noalias() = Quu_ * k_[i];
  Vx_[i] = Qx_;
  Vx_[i].noalias() -= K_[i].transpose() * Qu_[i];
  Vx_[i].noalias() -= Qxu_ * k_[i];
  Vx_[i].noalias() += K_[i].transpose() * Quuk_[i];
  QxuK_.noalias() = Qxu_ * K_[i];
  Qxx_ -= QxuK_ + QxuK_.transpose();
  Qxx_.noalias() += K_[i].transpose() * Quu_ * K_[i];
  for (int j : free_[i]) stop_ += Qu_[i](j) * Qu_[i](j);
}

}  // namespace poseservo::control
