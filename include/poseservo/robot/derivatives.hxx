#pragma once
// Template bodies of the dynamics derivatives. Included by derivatives.hpp.

#include "poseservo/robot/argument_checks.hpp"

namespace poseservo::robot {
namespace detail {

/// C + C^T with C = I (v x), the only form of C the derivatives need, for a motion v = [l; w]
/// and I = [m 1, -h^; h^, I_o]. With W = w^, V = l^ and a^ b^ = b a^T - (a . b) 1:
///   C = [m W, m V - h^ W; h^ W, h^ V + I_o W],
///   C + C^T = [0, p^; -p^, B],  p = m l - h x w (the linear momentum of I v),
///   B = l h^T + h l^T - 2 (h . l) 1 + I_o W + (I_o W)^T.
/// Both blocks are linear in (I, v), so subtree sums are sums of p (the momentum's, already
/// summed) and of B: 9 numbers instead of C's 36. This returns B.
template <class S>
inline Eigen::Matrix<S, 3, 3> symmetricCrossBlock(const Inertia<S>& I, const Vector6<S>& m) {
  using Matrix3 = Eigen::Matrix<S, 3, 3>;
  const auto l = m.template head<3>(), w = m.template tail<3>();
  const auto& Io = I.rotational;
  const auto& h = I.first_moment;
  Matrix3 IW;  // column j = I_o (w x e_j)
  IW.col(0) = w(2) * Io.col(1) - w(1) * Io.col(2);
  IW.col(1) = w(0) * Io.col(2) - w(2) * Io.col(0);
  IW.col(2) = w(1) * Io.col(0) - w(0) * Io.col(1);
  Matrix3 B = IW + IW.transpose();
  B.noalias() += l * h.transpose() + h * l.transpose();
  B.diagonal().array() -= S(2) * h.dot(l);
  return B;
}

/// (C + C^T) x from p and B (symmetricCrossBlock): [p x x_w; x_l x p + B x_w].
template <class S>
inline Vector6<S> symmetricCrossTimes(const Eigen::Matrix<S, 3, 1>& p, const Eigen::Matrix<S, 3, 3>& B,
                                      const Vector6<S>& x) {
  Vector6<S> r;
  r.template head<3>() = p.cross(x.template tail<3>());
  r.template tail<3>() = x.template head<3>().cross(p);
  r.template tail<3>().noalias() += B * x.template tail<3>();
  return r;
}

/// Forward pass: world placements and axes S_i, velocities, accelerations (gravity as the
/// base's acceleration), and per body its world inertia, momentum, force and B.
template <class S>
void rneaDerivativesForward(const Model<S>& model, Data<S>& data, const VectorXRef<S>& q,
                            const VectorXRef<S>& v, const VectorXRef<S>& a) {
  const Vector6<S> a0 = gravityAcceleration(model);
  for (int i = 1; i < model.njoints; ++i) updatePlacement(model, data, i, q(i - 1));
  for (int i = 1; i < model.njoints; ++i) {
    const auto k = std::size_t(i);
    const int parent = model.parents[k];
    const Vector6<S> Si = worldMotionSubspace(data.oMi[k], model.joint_types[k]);
    data.oS[k] = Si;
    // Each vector is formed in a local and stored once (a stored vector changed in place and
    // read again stalls on store forwarding).
    Vector6<S> ov = Si * v(i - 1), oa = Si * a(i - 1);
    if (parent > 0) {
      ov += data.ov[std::size_t(parent)];
      oa += data.oa[std::size_t(parent)];
    } else {
      oa += a0;
    }
    oa += crossMotion(ov, Si) * v(i - 1);
    data.ov[k] = ov;
    data.oa[k] = oa;
    Inertia<S>& I = data.Ycrb[k];
    I = model.inertias[k].transformed(data.oMi[k]);
    const Vector6<S> oh = I * ov;
    data.oh[k] = oh;
    data.of[k] = I * oa + crossForce(ov, oh);
    data.oB[k] = symmetricCrossBlock(I, ov);
  }
}

/// Backward pass: subtree sums in place (force, momentum, inertia, B), tau, Ic_i S_i, the
/// per-joint vector rC_i = (Cc + Cc^T) S_i + S_i x* H_i, and the mass matrix
/// M(j, i) = S_j . Ic_i S_i for j = i and each ancestor j (armature on the diagonal).
template <class S>
void rneaDerivativesBackward(const Model<S>& model, Data<S>& data, const VectorXRef<S>& a) {
  for (int i = model.njoints - 1; i > 0; --i) {
    const auto k = std::size_t(i);
    const Vector6<S>& Si = data.oS[k];
    data.tau(i - 1) = Si.dot(data.of[k]) + model.armature(i - 1) * a(i - 1);
    data.rI[k] = data.Ycrb[k] * Si;
    // (Cc^T - Bc^T) S_i + S_i x* H_i (Bc^T S_i = -Cc S_i): with (u x S_i) . H = u . (S_i x* H),
    // each column's terms in u and S_k below become single dot products with it.
    data.rC[k] =
        symmetricCrossTimes<S>(data.oh[k].template head<3>(), data.oB[k], Si) + crossForce(Si, data.oh[k]);
    data.M(i - 1, i - 1) = Si.dot(data.rI[k]) + model.armature(i - 1);
    for (int j = model.parents[k]; j > 0; j = model.parents[std::size_t(j)])
      data.M(j - 1, i - 1) = data.M(i - 1, j - 1) = data.oS[std::size_t(j)].dot(data.rI[k]);
    const int parent = model.parents[k];
    if (parent > 0) {
      const auto p = std::size_t(parent);
      data.of[p] += data.of[k];
      data.oh[p] += data.oh[k];
      data.Ycrb[p] += data.Ycrb[k];
      data.oB[p] += data.oB[k];
    }
  }
}

/// Column pass: d tau / d q_k and d tau / d v_k. Joints in the subtree of k use their own
/// composites; strict ancestors of k see the derivative of the whole subtree force of k.
template <class S>
void rneaDerivativesColumns(const Model<S>& model, Data<S>& data) {
  const Vector6<S> a0 = gravityAcceleration(model);
  for (int kj = 1; kj < model.njoints; ++kj) {
    const auto k = std::size_t(kj);
    const int parent = model.parents[k];
    const Vector6<S> vp = parent > 0 ? data.ov[std::size_t(parent)] : Vector6<S>::Zero();
    const Vector6<S> ap = parent > 0 ? data.oa[std::size_t(parent)] : a0;
    const Vector6<S>& Sk = data.oS[k];
    const Vector6<S> u = crossMotion(Sk, vp);
    const Vector6<S> y = crossMotion(u, vp) - crossMotion(Sk, ap);
    for (int ij = kj; ij <= model.subtree_last[k]; ++ij) {
      const auto i = std::size_t(ij);
      data.dtau_dq(ij - 1, kj - 1) = data.rI[i].dot(y) + data.rC[i].dot(u);
      data.dtau_dv(ij - 1, kj - 1) = -data.rC[i].dot(Sk) - S(2) * data.rI[i].dot(u);
    }
    if (parent == 0) continue;
    const Vector6<S> dF_dq = crossForce(Sk, data.of[k]) + data.Ycrb[k] * y - crossForce(u, data.oh[k]) +
                             symmetricCrossTimes<S>(data.oh[k].template head<3>(), data.oB[k], u);
    // -(Cc^T + Cc) S_k + S_k x* H_k, with rC[k] = (Cc^T + Cc) S_k + S_k x* H_k from above.
    const Vector6<S> dF_dv = S(2) * (crossForce(Sk, data.oh[k]) - data.Ycrb[k] * u) - data.rC[k];
    for (int ij = parent; ij > 0; ij = model.parents[std::size_t(ij)]) {
      data.dtau_dq(ij - 1, kj - 1) = data.oS[std::size_t(ij)].dot(dF_dq);
      data.dtau_dv(ij - 1, kj - 1) = data.oS[std::size_t(ij)].dot(dF_dv);
    }
  }
}

/// Joints on different branches do not interact: zeros there (nothing to do for a chain).
template <class S>
void zeroUnrelatedJoints(const Model<S>& model, Data<S>& data) {
  bool chain = true;
  for (int i = 2; i < model.njoints && chain; ++i) chain = model.parents[std::size_t(i)] == i - 1;
  if (chain) return;
  for (int kj = 1; kj < model.njoints; ++kj)
    for (int ij = 1; ij < model.njoints; ++ij)
      if (!model.supports(kj, ij) && !model.supports(ij, kj)) {
        data.dtau_dq(ij - 1, kj - 1) = S(0);
        data.dtau_dv(ij - 1, kj - 1) = S(0);
        data.M(ij - 1, kj - 1) = S(0);
      }
}

/// Turns the passes run at a = 0 into those at a = ddq, without running them again. The
/// accelerations grow by da_k = da_parent + S_k ddq_k; a subtree's force by
/// sum over its bodies m of I_m da_m = Ic_k da_k + sum over the strict subtree j of Ic_j S_j ddq_j.
template <class S>
void addJointAccelerations(const Model<S>& model, Data<S>& data) {
  for (int i = 1; i < model.njoints; ++i) {
    const auto k = std::size_t(i);
    const int parent = model.parents[k];
    data.c[k] = data.oS[k] * data.ddq(i - 1);
    if (parent > 0) data.c[k] += data.c[std::size_t(parent)];
    data.oa[k] += data.c[k];
    data.U[k].setZero();  // sum of Ic_j S_j ddq_j over the strict subtree
  }
  for (int i = model.njoints - 1; i > 0; --i) {
    const auto k = std::size_t(i);
    data.of[k] += data.Ycrb[k] * data.c[k] + data.U[k];
    const int parent = model.parents[k];
    if (parent > 0) data.U[std::size_t(parent)] += data.rI[k] * data.ddq(i - 1) + data.U[k];
  }
}

}  // namespace detail

template <class S>
void computeRNEADerivatives(const Model<S>& model, Data<S>& data, const VectorXRef<S>& q,
                            const VectorXRef<S>& v, const VectorXRef<S>& a) {
  detail::checkData(model, data, "computeRNEADerivatives");
  detail::checkSize(q.size(), model.nq, "computeRNEADerivatives", "q");
  detail::checkSize(v.size(), model.nv, "computeRNEADerivatives", "v");
  detail::checkSize(a.size(), model.nv, "computeRNEADerivatives", "a");
  detail::rneaDerivativesForward(model, data, q, v, a);
  detail::rneaDerivativesBackward(model, data, a);
  detail::rneaDerivativesColumns(model, data);
  detail::zeroUnrelatedJoints(model, data);
}

template <class S>
void computeABADerivativesAt(const Model<S>& model, Data<S>& data, const VectorXRef<S>& q,
                             const VectorXRef<S>& v, const VectorXRef<S>& ddq) {
  detail::checkData(model, data, "computeABADerivativesAt");
  detail::checkSize(q.size(), model.nq, "computeABADerivativesAt", "q");
  detail::checkSize(v.size(), model.nv, "computeABADerivativesAt", "v");
  detail::checkSize(ddq.size(), model.nv, "computeABADerivativesAt", "ddq");
  computeRNEADerivatives(model, data, q, v, ddq);  // also fills data.M
  spd::invert(data.M, data.L, data.Minv);
  // Coefficient-wise products: fewer instructions than the blocked GEMM path at this size.
  data.ddq_dq.noalias() = -data.Minv.lazyProduct(data.dtau_dq);
  data.ddq_dv.noalias() = -data.Minv.lazyProduct(data.dtau_dv);
  if (ddq.data() != data.ddq.data()) data.ddq = ddq;
}

template <class S>
void computeGeneralizedGravityDerivatives(const Model<S>& model, Data<S>& data, const VectorXRef<S>& q) {
  detail::checkData(model, data, "computeGeneralizedGravityDerivatives");
  detail::checkSize(q.size(), model.nq, "computeGeneralizedGravityDerivatives", "q");
  forwardKinematics(model, data, q);
  computeGeneralizedGravityDerivatives(model, data);
}

template <class S>
void computeGeneralizedGravityDerivatives(const Model<S>& model, Data<S>& data) {
  detail::checkData(model, data, "computeGeneralizedGravityDerivatives");
  computeGeneralizedGravity(model, data);  // composite masses and first moments
  computeGeneralizedGravityDerivativesFromGravity(model, data);
}

template <class S>
void jointJacobiansFromDerivatives(const Model<S>& model, Data<S>& data) {
  detail::checkData(model, data, "jointJacobiansFromDerivatives");
  for (int i = 1; i < model.njoints; ++i) data.J.col(i - 1) = data.oS[std::size_t(i)];
}

template <class S>
void computeGeneralizedGravityDerivativesFromGravity(const Model<S>& model, Data<S>& data) {
  detail::checkData(model, data, "computeGeneralizedGravityDerivativesFromGravity");
  // g = dU/dq with U = a0 . H_total. Moving q_k turns (or shifts) the subtree of k, so the
  // subtree's first moment H_k changes by dH_k = w_k x H_k + M_k v_k (S_k = (v_k, w_k)) and its
  // mass not at all; a joint i at or above k sees d g_i / d q_k = w_i . (dH_k x a0) (zero for a
  // prismatic i). The matrix is symmetric (a Hessian); joints on other branches do not interact.
  const Eigen::Matrix<S, 3, 1> a0 = -model.gravity;
  data.dg_dq.setZero();
  for (int kj = 1; kj < model.njoints; ++kj) {
    const auto k = std::size_t(kj);
    const auto& R = data.oMi[k].rotationMatrix();
    Eigen::Matrix<S, 3, 1> dH;
    if (model.joint_types[k] == JointType::revolute) {
      const Eigen::Matrix<S, 3, 1> w = R.col(2);
      dH = w.cross(data.oH[k] - data.Mc(kj - 1) * data.oMi[k].translation());  // v = p x w
    } else {
      dH = data.Mc(kj - 1) * R.col(2);
    }
    const Eigen::Matrix<S, 3, 1> c = dH.cross(a0);
    for (int ij = kj; ij > 0; ij = model.parents[std::size_t(ij)]) {
      const auto i = std::size_t(ij);
      if (model.joint_types[i] != JointType::revolute) continue;
      const S value = data.oMi[i].rotationMatrix().col(2).dot(c);
      data.dg_dq(ij - 1, kj - 1) = value;
      data.dg_dq(kj - 1, ij - 1) = value;
    }
  }
}

template <class S>
void computeABADerivatives(const Model<S>& model, Data<S>& data, const VectorXRef<S>& q,
                           const VectorXRef<S>& v, const VectorXRef<S>& tau) {
  detail::checkData(model, data, "computeABADerivatives");
  detail::checkSize(q.size(), model.nq, "computeABADerivatives", "q");
  detail::checkSize(v.size(), model.nv, "computeABADerivatives", "v");
  detail::checkSize(tau.size(), model.nv, "computeABADerivatives", "tau");
  // No ABA pass: the RNEA passes at a = 0 give b(q, v) (in data.tau) and M, ddq = M^-1 (tau - b)
  // comes from the inverse needed anyway, and the passes are moved to a = ddq by
  // addJointAccelerations before the columns.
  data.u.setZero();
  detail::rneaDerivativesForward(model, data, q, v, VectorXRef<S>(data.u));
  detail::rneaDerivativesBackward(model, data, VectorXRef<S>(data.u));
  detail::zeroUnrelatedJoints(model, data);  // before M is inverted; no pass below writes there
  spd::invert(data.M, data.L, data.Minv);
  data.u = tau - data.tau;
  data.ddq.noalias() = data.Minv.lazyProduct(data.u);
  data.tau = tau;
  detail::addJointAccelerations(model, data);
  detail::rneaDerivativesColumns(model, data);
  data.ddq_dq.noalias() = -data.Minv.lazyProduct(data.dtau_dq);
  data.ddq_dv.noalias() = -data.Minv.lazyProduct(data.dtau_dv);
}

}  // namespace poseservo::robot
