#pragma once
// Template bodies of the dynamics derivatives. Included by derivatives.hpp.

#include "poseservo/robot/argument_checks.hpp"

namespace poseservo::robot {
namespace detail {

/// I (v x) by 3x3 blocks: [m I, -h^; h^, I_o] [w^, v^; 0, w^] = [m w^, m v^ - h^ w^; h^ w^, h^ v^ + I_o w^]
/// (a third of the multiplications of the 6x6 product).
template <class S>
inline Matrix6<S> inertiaTimesCrossMotion(const Inertia<S>& I, const Vector6<S>& m) {
  using Matrix3 = Eigen::Matrix<S, 3, 3>;
  const Matrix3 V = SO3<S>::hat(m.template head<3>()), W = SO3<S>::hat(m.template tail<3>());
  const Matrix3 H = SO3<S>::hat(I.first_moment);
  const Matrix3 HW = H * W;
  Matrix6<S> C;
  C.template block<3, 3>(0, 0) = I.mass * W;
  C.template block<3, 3>(0, 3) = I.mass * V - HW;
  C.template block<3, 3>(3, 0) = HW;
  C.template block<3, 3>(3, 3).noalias() = H * V + I.rotational * W;
  return C;
}

}  // namespace detail

template <class S>
void computeRNEADerivatives(const Model<S>& model, Data<S>& data, const VectorXRef<S>& q,
                            const VectorXRef<S>& v, const VectorXRef<S>& a) {
  detail::checkData(model, data, "computeRNEADerivatives");
  detail::checkSize(q.size(), model.nq, "computeRNEADerivatives", "q");
  detail::checkSize(v.size(), model.nv, "computeRNEADerivatives", "v");
  detail::checkSize(a.size(), model.nv, "computeRNEADerivatives", "a");
  const int n = model.njoints;
  // Forward: world-frame axes S_i, velocities, accelerations (gravity as base acceleration),
  // and each body's force, momentum, inertia and C_i = I_i (v_i x). The other product the
  // derivation needs, B_i = (v_i x*) I_i, is -C_i^T because I_i is symmetric.
  const Vector6<S> a0 = detail::gravityAcceleration(model);
  for (int i = 1; i < n; ++i) {
    const auto k = std::size_t(i);
    detail::updatePlacement(model, data, i, q(i - 1));
    const int parent = model.parents[k];
    const Vector6<S> Si = actMotion(data.oMi[k], detail::jointMotionSubspace<S>(model.joint_types[k]));
    data.oS[k] = Si;
    if (parent > 0) {
      data.ov[k] = data.ov[std::size_t(parent)] + Si * v(i - 1);
      data.oa[k] = data.oa[std::size_t(parent)] + Si * a(i - 1);
    } else {
      data.ov[k] = Si * v(i - 1);
      data.oa[k] = a0 + Si * a(i - 1);
    }
    data.oa[k] += crossMotion(data.ov[k], Si) * v(i - 1);
    Inertia<S>& I = data.Ycrb[k];
    I = model.inertias[k].transformed(data.oMi[k]);
    data.oh[k] = I * data.ov[k];
    data.of[k] = I * data.oa[k] + crossForce(data.ov[k], data.oh[k]);
    data.oCc[k] = detail::inertiaTimesCrossMotion(I, data.ov[k]);  // C_i = I_i (v_i x)
  }
  // Backward: composites over each subtree, summed in place into the parent.
  for (int i = n - 1; i > 0; --i) {
    const auto k = std::size_t(i);
    const Vector6<S>& Si = data.oS[k];
    data.tau(i - 1) = Si.dot(data.of[k]) + model.armature(i - 1) * a(i - 1);
    data.rI[k] = data.Ycrb[k] * Si;  // Ic S_i
    // (Cc^T - Bc^T) S_i + S_i x* H_i (Bc^T S_i = -Cc S_i): with (u x S_i) . H = u . (S_i x* H),
    // each column's terms in u and S_k below become single dot products with it.
    data.rC[k] = data.oCc[k].transpose() * Si + data.oCc[k] * Si + crossForce(Si, data.oh[k]);
    const int parent = model.parents[k];
    if (parent > 0) {
      const auto p = std::size_t(parent);
      data.of[p] += data.of[k];
      data.oh[p] += data.oh[k];
      data.Ycrb[p] += data.Ycrb[k];
      data.oCc[p] += data.oCc[k];
    }
  }
  // Each column k: joints in the subtree of k use their own composites; strict ancestors of k
  // see the derivative of the whole subtree force of k. The mass matrix comes for free:
  // M(k, i) = S_k . Ic_i S_i for i in the subtree of k.
  for (int kj = 1; kj < n; ++kj) {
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
      data.M(kj - 1, ij - 1) = data.M(ij - 1, kj - 1) = Sk.dot(data.rI[i]);
    }
    data.M(kj - 1, kj - 1) += model.armature(kj - 1);
    if (parent == 0) continue;
    const Matrix6<S>& Cc = data.oCc[k];
    const Vector6<S> dF_dq = crossForce(Sk, data.of[k]) + data.Ycrb[k] * y - crossForce(u, data.oh[k]) +
                             Cc.transpose() * u + Cc * u;
    // -(Cc^T + Cc) S_k + S_k x* H_k, with rC[k] = (Cc^T + Cc) S_k + S_k x* H_k from above.
    const Vector6<S> dF_dv = S(2) * (crossForce(Sk, data.oh[k]) - data.Ycrb[k] * u) - data.rC[k];
    for (int ij = parent; ij > 0; ij = model.parents[std::size_t(ij)]) {
      data.dtau_dq(ij - 1, kj - 1) = data.oS[std::size_t(ij)].dot(dF_dq);
      data.dtau_dv(ij - 1, kj - 1) = data.oS[std::size_t(ij)].dot(dF_dv);
    }
  }
  // Joints on different branches do not interact.
  for (int kj = 1; kj < n; ++kj)
    for (int ij = 1; ij < n; ++ij)
      if (!model.supports(kj, ij) && !model.supports(ij, kj)) {
        data.dtau_dq(ij - 1, kj - 1) = S(0);
        data.dtau_dv(ij - 1, kj - 1) = S(0);
        data.M(ij - 1, kj - 1) = S(0);
      }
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
  aba(model, data, q, v, tau);
  computeABADerivativesAt(model, data, q, v, data.ddq);  // nothing below writes data.ddq until the end
}

}  // namespace poseservo::robot
