#pragma once
// Template bodies of the dynamics algorithms. Included by dynamics.hpp.

#include "poseservo/core/small_spd.hpp"
#include "poseservo/robot/argument_checks.hpp"
#include "poseservo/robot/kinematics.hpp"

namespace poseservo::robot {
namespace detail {

template <class S>
inline S motionSubspaceDot(JointType type, const Vector6<S>& f) {
  return f(type == JointType::revolute ? 5 : 2);
}

/// motionSubspaceDot(type, actForce(X, f)) without the rest of the transformed force: the z
/// component of R n + p x (R f) (revolute) or of R f (prismatic), X = (R, p).
template <class S>
inline S forceAlongAxis(const SE3<S>& X, const Vector6<S>& f, JointType type) {
  const auto& R = X.rotationMatrix();
  const auto fl = f.template head<3>();
  if (type != JointType::revolute) return R.row(2).dot(fl);
  const auto& p = X.translation();
  return R.row(2).dot(f.template tail<3>()) + p(0) * R.row(1).dot(fl) - p(1) * R.row(0).dot(fl);
}

template <class S>
inline Vector6<S> gravityAcceleration(const Model<S>& model) {
  Vector6<S> a0 = Vector6<S>::Zero();
  a0.template head<3>() = -model.gravity;  // the base accelerates upward instead of bodies falling
  return a0;
}

// The per-joint steps of RNEA and ABA work on 3-vector locals and store each spatial vector once.
// Written on Vector6 values (whole vectors stored, one element changed, the whole vector loaded
// again) the same steps spent about a third of their time in store-forwarding stalls.

/// A motion m given in the parent frame, expressed in the child frame (X = X_parent_child):
/// [R^T (v - p x w); R^T w].
template <class S>
inline void motionInChild(const SE3<S>& X, const Vector6<S>& m, Eigen::Matrix<S, 3, 1>& lin,
                          Eigen::Matrix<S, 3, 1>& ang) {
  const auto& Rt = X.rotationMatrix().transpose();
  ang.noalias() = Rt * m.template tail<3>();
  lin.noalias() = Rt * (m.template head<3>() - X.translation().cross(m.template tail<3>()));
}

/// The base's acceleration -gravity (the base accelerates upward instead of the bodies falling),
/// expressed in a child of the base.
template <class S>
inline void baseAccelerationInChild(const Model<S>& model, const SE3<S>& X, Eigen::Matrix<S, 3, 1>& lin,
                                    Eigen::Matrix<S, 3, 1>& ang) {
  lin.noalias() = X.rotationMatrix().transpose() * (-model.gravity);
  ang.setZero();
}

/// One joint of RNEA's forward pass: the body's velocity, acceleration and net force (Newton-Euler)
/// from its parent's.
template <class S>
inline void rneaForwardStep(const Model<S>& model, Data<S>& data, int i, S qd, S qdd) {
  using Vector3 = Eigen::Matrix<S, 3, 1>;
  const auto k = std::size_t(i);
  const int parent = model.parents[k];
  Vector3 vl, w, al, aw;
  if (parent > 0) {
    motionInChild(data.liMi[k], data.v[std::size_t(parent)], vl, w);
    motionInChild(data.liMi[k], data.a[std::size_t(parent)], al, aw);
  } else {
    vl.setZero();
    w.setZero();
    baseAccelerationInChild(model, data.liMi[k], al, aw);
  }
  // S qd with S = z (revolute: angular, prismatic: linear), and the bias v x (S qd).
  if (model.joint_types[k] == JointType::revolute) {
    w.z() += qd;
    al += Vector3(vl.y() * qd, -vl.x() * qd, S(0));
    aw += Vector3(w.y() * qd, -w.x() * qd, S(0));
    aw.z() += qdd;
  } else {
    vl.z() += qd;
    al += Vector3(w.y() * qd, -w.x() * qd, S(0));
    al.z() += qdd;
  }
  // f = I a + v x* (I v), with I = [m 1, -h^; h^, I_o].
  const Inertia<S>& I = model.inertias[k];
  const Vector3& h = I.first_moment;
  const Vector3 Iv_lin = I.mass * vl - h.cross(w);
  const Vector3 Iv_ang = I.rotational * w + h.cross(vl);
  Vector6<S>& f = data.f[k];
  f.template head<3>() = I.mass * al - h.cross(aw) + w.cross(Iv_lin);
  f.template tail<3>() = I.rotational * aw + h.cross(al) + w.cross(Iv_ang) + vl.cross(Iv_lin);
  data.v[k].template head<3>() = vl;
  data.v[k].template tail<3>() = w;
  data.a[k].template head<3>() = al;
  data.a[k].template tail<3>() = aw;
}
}  // namespace detail

template <class S>
const typename Data<S>::VectorX& rnea(const Model<S>& model, Data<S>& data, const VectorXRef<S>& q,
                                      const VectorXRef<S>& v, const VectorXRef<S>& a) {
  detail::checkData(model, data, "rnea");
  detail::checkSize(q.size(), model.nq, "rnea", "q");
  detail::checkSize(v.size(), model.nv, "rnea", "v");
  detail::checkSize(a.size(), model.nv, "rnea", "a");
  // The placements first: independent of each other, they overlap in the CPU.
  for (int i = 1; i < model.njoints; ++i) detail::updateLocalPlacement(model, data, i, q(i - 1));
  for (int i = 1; i < model.njoints; ++i) detail::rneaForwardStep(model, data, i, v(i - 1), a(i - 1));
  for (int i = model.njoints - 1; i > 0; --i) {
    const auto k = std::size_t(i);
    data.tau(i - 1) =
        detail::motionSubspaceDot(model.joint_types[k], data.f[k]) + model.armature(i - 1) * a(i - 1);
    const int parent = model.parents[k];
    if (parent > 0) data.f[std::size_t(parent)] += actForce(data.liMi[k], data.f[k]);
  }
  return data.tau;
}

template <class S>
const typename Data<S>::VectorX& nonLinearEffects(const Model<S>& model, Data<S>& data,
                                                  const VectorXRef<S>& q, const VectorXRef<S>& v) {
  detail::checkData(model, data, "nonLinearEffects");
  detail::checkSize(q.size(), model.nq, "nonLinearEffects", "q");
  detail::checkSize(v.size(), model.nv, "nonLinearEffects", "v");
  data.nle = rnea(model, data, q, v, Data<S>::VectorX::Zero(model.nv));
  return data.nle;
}

template <class S>
const typename Data<S>::VectorX& computeGeneralizedGravity(const Model<S>& model, Data<S>& data,
                                                           const VectorXRef<S>& q) {
  detail::checkData(model, data, "computeGeneralizedGravity");
  detail::checkSize(q.size(), model.nq, "computeGeneralizedGravity", "q");
  forwardKinematics(model, data, q);
  return computeGeneralizedGravity(model, data);
}

template <class S>
const typename Data<S>::VectorX& computeGeneralizedGravity(const Model<S>& model, Data<S>& data) {
  detail::checkData(model, data, "computeGeneralizedGravity");
  // With v = a = 0 only masses and first moments enter: g_i = S_i . (M_i a0, H_i x a0) with the
  // subtree's mass M_i and first moment H_i in the world frame (a0 = -gravity).
  const Eigen::Matrix<S, 3, 1> a0 = -model.gravity;
  for (int i = 1; i < model.njoints; ++i) {
    const auto k = std::size_t(i);
    const Inertia<S>& I = model.inertias[k];
    data.oH[k] = data.oMi[k].rotationMatrix() * I.first_moment + I.mass * data.oMi[k].translation();
    data.Mc(i - 1) = I.mass;
  }
  for (int i = model.njoints - 1; i > 0; --i) {
    const auto k = std::size_t(i);
    const int parent = model.parents[k];
    if (parent > 0) {
      data.oH[std::size_t(parent)] += data.oH[k];
      data.Mc(parent - 1) += data.Mc(i - 1);
    }
    const auto& R = data.oMi[k].rotationMatrix();
    if (model.joint_types[k] == JointType::revolute) {
      const Eigen::Matrix<S, 3, 1> w = R.col(2);
      // S = (p x w, w): (p x w) . (M a0) + w . (H x a0) = w . ((H - M p) x a0).
      data.g(i - 1) = w.dot((data.oH[k] - data.Mc(i - 1) * data.oMi[k].translation()).cross(a0));
    } else {
      data.g(i - 1) = data.Mc(i - 1) * R.col(2).dot(a0);
    }
  }
  return data.g;
}

namespace detail {

/// Ic S for a joint along or about its local z: a column of the 6x6 inertia [m 1, -h^; h^, I_o],
/// read off instead of multiplied.
template <class S>
inline Vector6<S> inertiaTimesJointAxis(const Inertia<S>& I, JointType type) {
  const auto& h = I.first_moment;
  Vector6<S> F;
  if (type == JointType::revolute)  // [-h x z; I_o z]
    F << -h(1), h(0), S(0), I.rotational(0, 2), I.rotational(1, 2), I.rotational(2, 2);
  else  // [m z; h x z]
    F << S(0), S(0), I.mass, h(1), -h(0), S(0);
  return F;
}

}  // namespace detail

template <class S>
const typename Data<S>::MatrixX& crba(const Model<S>& model, Data<S>& data, const VectorXRef<S>& q) {
  detail::checkData(model, data, "crba");
  detail::checkSize(q.size(), model.nq, "crba", "q");
  // In joint frames (Featherstone's form): Ic_i S_i is a column of Ic_i, carried up the chain by
  // one force transform per level, all columns of a subtree together. (The world-frame form,
  // Pinocchio's WORLD convention, needs world placements and inertias and measured 12 % slower
  // here for the Panda.)
  for (int i = 1; i < model.njoints; ++i) detail::updateLocalPlacement(model, data, i, q(i - 1));
  for (int i = 1; i < model.njoints; ++i) data.Ycrb[std::size_t(i)] = model.inertias[std::size_t(i)];
  for (int i = model.njoints - 1; i > 0; --i) {
    const auto k = std::size_t(i);
    data.Fcrb[k] = detail::inertiaTimesJointAxis(data.Ycrb[k], model.joint_types[k]);
    data.M(i - 1, i - 1) =
        detail::motionSubspaceDot(model.joint_types[k], data.Fcrb[k]) + model.armature(i - 1);
    const int parent = model.parents[k];
    if (parent == 0) continue;
    data.Ycrb[k].addTransformedTo(data.liMi[k], data.Ycrb[std::size_t(parent)]);
    // Every column l of the subtree has its force Ic_l S_l in this frame now; carry them all to
    // the parent together (independent of each other, unlike one column's chain to the root).
    const JointType parent_type = model.joint_types[std::size_t(parent)];
    if (model.parents[std::size_t(parent)] == 0) {
      // The parent is a root joint: nothing carries these forces further, so only their
      // component along its axis is formed (a third of a force transform).
      for (int l = i; l <= model.subtree_last[k]; ++l) {
        const S m_pl = detail::forceAlongAxis(data.liMi[k], data.Fcrb[std::size_t(l)], parent_type);
        data.M(parent - 1, l - 1) = data.M(l - 1, parent - 1) = m_pl;
      }
      continue;
    }
    for (int l = i; l <= model.subtree_last[k]; ++l) {
      Vector6<S>& F = data.Fcrb[std::size_t(l)];
      F = actForce(data.liMi[k], F);
      data.M(parent - 1, l - 1) = data.M(l - 1, parent - 1) = detail::motionSubspaceDot(parent_type, F);
    }
  }
  return data.M;
}

namespace detail {

/// An articulated-body inertia given in the child frame, expressed in the parent frame:
/// Ad(X^-1)^T Ia Ad(X^-1) with X = X_parent_child, by 3x3 blocks (half the work of 6x6 products).
template <class S>
inline void addTransformedInertia(const SE3<S>& X, const Matrix6<S>& Ia, Matrix6<S>& out) {
  using Matrix3 = Eigen::Matrix<S, 3, 3>;
  const Matrix3& R = X.rotationMatrix();
  const Matrix3 P = SO3<S>::hat(X.translation());
  const Matrix3 A = R * Ia.template block<3, 3>(0, 0) * R.transpose();
  const Matrix3 B = R * Ia.template block<3, 3>(0, 3) * R.transpose();
  const Matrix3 C = R * Ia.template block<3, 3>(3, 3) * R.transpose();
  const Matrix3 AP = A * P;
  const Matrix3 PB = P * B;
  const Matrix3 Bp = B - AP;
  const Matrix3 D = C + PB + PB.transpose() - P * AP;
  // Element loops: Eigen's block += kept a call per block here.
  for (int c = 0; c < 3; ++c)
    for (int r = 0; r < 3; ++r) {
      out(r, c) += A(r, c);
      out(r, c + 3) += Bp(r, c);
      out(c + 3, r) += Bp(r, c);
      out(r + 3, c + 3) += D(r, c);
    }
}

/// ABA pass 1 for one joint: velocity v, bias acceleration c = v x (S qd), bias force
/// pA = v x* (I v), and the articulated inertia initialised to the body's.
template <class S>
inline void abaVelocityStep(const Model<S>& model, Data<S>& data, int i, S qd) {
  using Vector3 = Eigen::Matrix<S, 3, 1>;
  const auto k = std::size_t(i);
  const int parent = model.parents[k];
  Vector3 vl, w;
  if (parent > 0) {
    motionInChild(data.liMi[k], data.v[std::size_t(parent)], vl, w);
  } else {
    vl.setZero();
    w.setZero();
  }
  if (model.joint_types[k] == JointType::revolute) {
    w.z() += qd;
    data.c[k].template head<3>() = Vector3(vl.y() * qd, -vl.x() * qd, S(0));
    data.c[k].template tail<3>() = Vector3(w.y() * qd, -w.x() * qd, S(0));
  } else {
    vl.z() += qd;
    data.c[k].template head<3>() = Vector3(w.y() * qd, -w.x() * qd, S(0));
    data.c[k].template tail<3>().setZero();
  }
  const Inertia<S>& I = model.inertias[k];
  const Vector3& h = I.first_moment;
  const Vector3 Iv_lin = I.mass * vl - h.cross(w);
  const Vector3 Iv_ang = I.rotational * w + h.cross(vl);
  data.pA[k].template head<3>() = w.cross(Iv_lin);
  data.pA[k].template tail<3>() = w.cross(Iv_ang) + vl.cross(Iv_lin);
  data.v[k].template head<3>() = vl;
  data.v[k].template tail<3>() = w;
  I.matrix(data.Yaba[k]);
}

/// ABA pass 3 for one joint: the joint acceleration q̈ = (u - U . a_in) / D and the body's
/// acceleration a = a_in + S q̈, with a_in the parent's acceleration in this frame plus c.
template <class S>
inline void abaAccelerationStep(const Model<S>& model, Data<S>& data, int i) {
  using Vector3 = Eigen::Matrix<S, 3, 1>;
  const auto k = std::size_t(i);
  const int parent = model.parents[k];
  Vector3 al, aw;
  if (parent > 0)
    motionInChild(data.liMi[k], data.a[std::size_t(parent)], al, aw);
  else
    baseAccelerationInChild(model, data.liMi[k], al, aw);
  al += data.c[k].template head<3>();
  aw += data.c[k].template tail<3>();
  const S ddq =
      (data.u(i - 1) - data.U[k].template head<3>().dot(al) - data.U[k].template tail<3>().dot(aw)) /
      data.D(i - 1);
  data.ddq(i - 1) = ddq;
  if (model.joint_types[k] == JointType::revolute)
    aw.z() += ddq;
  else
    al.z() += ddq;
  data.a[k].template head<3>() = al;
  data.a[k].template tail<3>() = aw;
}
}  // namespace detail

template <class S>
const typename Data<S>::VectorX& aba(const Model<S>& model, Data<S>& data, const VectorXRef<S>& q,
                                     const VectorXRef<S>& v, const VectorXRef<S>& tau) {
  detail::checkData(model, data, "aba");
  detail::checkSize(q.size(), model.nq, "aba", "q");
  detail::checkSize(v.size(), model.nv, "aba", "v");
  detail::checkSize(tau.size(), model.nv, "aba", "tau");
  // Pass 1: velocities, bias accelerations and forces.
  for (int i = 1; i < model.njoints; ++i) detail::updateLocalPlacement(model, data, i, q(i - 1));
  for (int i = 1; i < model.njoints; ++i) detail::abaVelocityStep(model, data, i, v(i - 1));
  // Pass 2: articulated-body inertias, from the leaves up.
  for (int i = model.njoints - 1; i > 0; --i) {
    const auto k = std::size_t(i);
    const int dof = model.joint_types[k] == JointType::revolute ? 5 : 2;
    data.U[k] = data.Yaba[k].col(dof);
    data.D(i - 1) = data.U[k](dof) + model.armature(i - 1);
    data.u(i - 1) = tau(i - 1) - data.pA[k](dof);
    const int parent = model.parents[k];
    if (parent == 0) continue;
    const S inv_d = S(1) / data.D(i - 1);
    Matrix6<S>& Ia = data.Yaba[k];  // reused in place: not needed after this point
    Ia.noalias() -= (data.U[k] * inv_d) * data.U[k].transpose();
    const Vector6<S> pa = data.pA[k] + Ia * data.c[k] + data.U[k] * (data.u(i - 1) * inv_d);
    detail::addTransformedInertia(data.liMi[k], Ia, data.Yaba[std::size_t(parent)]);
    data.pA[std::size_t(parent)] += actForce(data.liMi[k], pa);
  }
  // Pass 3: accelerations, from the base down.
  for (int i = 1; i < model.njoints; ++i) detail::abaAccelerationStep(model, data, i);
  return data.ddq;
}

template <class S>
const typename Data<S>::MatrixX& computeMinverse(const Model<S>& model, Data<S>& data,
                                                 const VectorXRef<S>& q) {
  detail::checkData(model, data, "computeMinverse");
  detail::checkSize(q.size(), model.nq, "computeMinverse", "q");
  crba(model, data, q);
  spd::invert(data.M, data.L, data.Minv);
  return data.Minv;
}

template <class S>
S kineticEnergy(const Model<S>& model, Data<S>& data, const VectorXRef<S>& q, const VectorXRef<S>& v) {
  detail::checkData(model, data, "kineticEnergy");
  detail::checkSize(q.size(), model.nq, "kineticEnergy", "q");
  detail::checkSize(v.size(), model.nv, "kineticEnergy", "v");
  crba(model, data, q);
  return S(0.5) * v.dot(data.M * v);
}

template <class S>
S potentialEnergy(const Model<S>& model, Data<S>& data, const VectorXRef<S>& q) {
  detail::checkData(model, data, "potentialEnergy");
  detail::checkSize(q.size(), model.nq, "potentialEnergy", "q");
  forwardKinematics(model, data, q);
  S energy = S(0);
  for (int i = 1; i < model.njoints; ++i) {
    const auto k = std::size_t(i);
    const Inertia<S>& I = model.inertias[k];
    const Eigen::Matrix<S, 3, 1> h_world =
        data.oMi[k].rotationMatrix() * I.first_moment + I.mass * data.oMi[k].translation();
    energy -= model.gravity.dot(h_world);
  }
  return energy;
}

}  // namespace poseservo::robot
