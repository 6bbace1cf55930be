#pragma once
// Template bodies of the dynamics algorithms. Included by dynamics.hpp.

#include "poseservo/robot/kinematics.hpp"

namespace poseservo::robot {
namespace detail {

template <class S>
S motionSubspaceDot(JointType type, const Vector6<S>& f) {
  return f(type == JointType::revolute ? 5 : 2);
}

template <class S>
Vector6<S> gravityAcceleration(const Model<S>& model) {
  Vector6<S> a0 = Vector6<S>::Zero();
  a0.template head<3>() = -model.gravity;  // the base accelerates upward instead of bodies falling
  return a0;
}

}  // namespace detail

template <class S>
const typename Data<S>::VectorX& rnea(const Model<S>& model, Data<S>& data, const VectorXRef<S>& q,
                                      const VectorXRef<S>& v, const VectorXRef<S>& a) {
  const Vector6<S> a0 = detail::gravityAcceleration(model);
  for (int i = 1; i < model.njoints; ++i) {
    const auto k = std::size_t(i);
    const JointType type = model.joint_types[k];
    detail::updatePlacement(model, data, i, q(i - 1));
    const Vector6<S> vj = detail::jointMotionSubspace(type, v(i - 1));
    const int parent = model.parents[k];
    const Vector6<S>& v_parent = parent > 0 ? data.v[std::size_t(parent)] : Vector6<S>::Zero().eval();
    const Vector6<S>& a_parent = parent > 0 ? data.a[std::size_t(parent)] : a0;
    data.v[k] = actInvMotion(data.liMi[k], v_parent) + vj;
    data.a[k] = actInvMotion(data.liMi[k], a_parent) + detail::jointMotionSubspace(type, a(i - 1)) +
                crossMotion(data.v[k], vj);
    const Inertia<S>& I = model.inertias[k];
    data.f[k] = I * data.a[k] + crossForce(data.v[k], I * data.v[k]);
  }
  for (int i = model.njoints - 1; i > 0; --i) {
    const auto k = std::size_t(i);
    data.tau(i - 1) = detail::motionSubspaceDot(model.joint_types[k], data.f[k]) + model.armature(i - 1) * a(i - 1);
    const int parent = model.parents[k];
    if (parent > 0) data.f[std::size_t(parent)] += actForce(data.liMi[k], data.f[k]);
  }
  return data.tau;
}

template <class S>
const typename Data<S>::VectorX& nonLinearEffects(const Model<S>& model, Data<S>& data, const VectorXRef<S>& q,
                                                  const VectorXRef<S>& v) {
  data.nle = rnea(model, data, q, v, Data<S>::VectorX::Zero(model.nv));
  return data.nle;
}

template <class S>
const typename Data<S>::VectorX& computeGeneralizedGravity(const Model<S>& model, Data<S>& data,
                                                           const VectorXRef<S>& q) {
  const typename Data<S>::VectorX zero = Data<S>::VectorX::Zero(model.nv);
  data.g = rnea(model, data, q, zero, zero);
  return data.g;
}

template <class S>
const typename Data<S>::MatrixX& crba(const Model<S>& model, Data<S>& data, const VectorXRef<S>& q) {
  forwardKinematics(model, data, q);
  for (int i = 1; i < model.njoints; ++i) data.Ycrb[std::size_t(i)] = model.inertias[std::size_t(i)];
  for (int i = model.njoints - 1; i > 0; --i) {
    const auto k = std::size_t(i);
    Vector6<S> F = data.Ycrb[k] * detail::jointMotionSubspace<S>(model.joint_types[k]);
    data.M(i - 1, i - 1) = detail::motionSubspaceDot(model.joint_types[k], F) + model.armature(i - 1);
    for (int j = i; model.parents[std::size_t(j)] > 0;) {
      F = actForce(data.liMi[std::size_t(j)], F);
      j = model.parents[std::size_t(j)];
      data.M(j - 1, i - 1) = data.M(i - 1, j - 1) = detail::motionSubspaceDot(model.joint_types[std::size_t(j)], F);
    }
    const int parent = model.parents[k];
    if (parent > 0) data.Ycrb[std::size_t(parent)] += data.Ycrb[k].transformed(data.liMi[k]);
  }
  return data.M;
}

template <class S>
const typename Data<S>::VectorX& aba(const Model<S>& model, Data<S>& data, const VectorXRef<S>& q,
                                     const VectorXRef<S>& v, const VectorXRef<S>& tau) {
  // Pass 1: velocities, bias accelerations and forces.
  for (int i = 1; i < model.njoints; ++i) {
    const auto k = std::size_t(i);
    detail::updatePlacement(model, data, i, q(i - 1));
    const Vector6<S> vj = detail::jointMotionSubspace(model.joint_types[k], v(i - 1));
    const int parent = model.parents[k];
    data.v[k] = parent > 0 ? Vector6<S>(actInvMotion(data.liMi[k], data.v[std::size_t(parent)]) + vj) : vj;
    data.c[k] = crossMotion(data.v[k], vj);
    const Inertia<S>& I = model.inertias[k];
    data.pA[k] = crossForce(data.v[k], I * data.v[k]);
    data.Yaba[k] = I.matrix();
  }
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
    const Matrix6<S> Ia = data.Yaba[k] - data.U[k] * data.U[k].transpose() * inv_d;
    const Vector6<S> pa = data.pA[k] + Ia * data.c[k] + data.U[k] * (data.u(i - 1) * inv_d);
    const Matrix6<S> A = data.liMi[k].inverse().adjoint();  // parent motion -> child motion
    data.Yaba[std::size_t(parent)].noalias() += A.transpose() * Ia * A;
    data.pA[std::size_t(parent)] += actForce(data.liMi[k], pa);
  }
  // Pass 3: accelerations, from the base down.
  const Vector6<S> a0 = detail::gravityAcceleration(model);
  for (int i = 1; i < model.njoints; ++i) {
    const auto k = std::size_t(i);
    const int parent = model.parents[k];
    const Vector6<S> a_in = actInvMotion(data.liMi[k], parent > 0 ? data.a[std::size_t(parent)] : a0) + data.c[k];
    data.ddq(i - 1) = (data.u(i - 1) - data.U[k].dot(a_in)) / data.D(i - 1);
    data.a[k] = a_in + detail::jointMotionSubspace(model.joint_types[k], data.ddq(i - 1));
  }
  return data.ddq;
}

template <class S>
const typename Data<S>::MatrixX& computeMinverse(const Model<S>& model, Data<S>& data, const VectorXRef<S>& q) {
  crba(model, data, q);
  data.llt.compute(data.M);
  data.Minv.setIdentity();
  data.llt.solveInPlace(data.Minv);
  return data.Minv;
}

template <class S>
S kineticEnergy(const Model<S>& model, Data<S>& data, const VectorXRef<S>& q, const VectorXRef<S>& v) {
  crba(model, data, q);
  return S(0.5) * v.dot(data.M * v);
}

template <class S>
S potentialEnergy(const Model<S>& model, Data<S>& data, const VectorXRef<S>& q) {
  forwardKinematics(model, data, q);
  S energy = S(0);
  for (int i = 1; i < model.njoints; ++i) {
    const auto k = std::size_t(i);
    const Inertia<S>& I = model.inertias[k];
    const Eigen::Matrix<S, 3, 1> h_world = data.oMi[k].rotationMatrix() * I.first_moment + I.mass * data.oMi[k].translation();
    energy -= model.gravity.dot(h_world);
  }
  return energy;
}

}  // namespace poseservo::robot
