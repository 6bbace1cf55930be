#pragma once
// Template bodies of the kinematics algorithms. Included by kinematics.hpp.

#include <cmath>

#include "poseservo/core/sincos.hpp"
#include "poseservo/robot/argument_checks.hpp"

namespace poseservo::robot {
namespace detail {

/// Motion subspace of a 1-DoF joint about/along local z, times a scalar.
template <class S>
inline Vector6<S> jointMotionSubspace(JointType type, S scale = S(1)) {
  Vector6<S> m = Vector6<S>::Zero();
  m(type == JointType::revolute ? 5 : 2) = scale;
  return m;
}

/// The joint's motion subspace in world coordinates, oMi = X_{world, i}: [p x z; z] for a
/// revolute joint, [z; 0] for a prismatic one (z = the joint axis, p = its origin).
template <class S>
inline Vector6<S> worldMotionSubspace(const SE3<S>& oMi, JointType type) {
  Vector6<S> s;
  const auto z = oMi.rotationMatrix().col(2);
  if (type == JointType::revolute) {
    s.template tail<3>() = z;
    s.template head<3>() = oMi.translation().cross(z);
  } else {
    s.template head<3>() = z;
    s.template tail<3>().setZero();
  }
  return s;
}

/// X_{parent, i}(q) = placement * jointTransform, specialised to avoid a full SE3 product.
template <class S>
inline SE3<S> jointPlacement(const SE3<S>& placement, JointType type, S qi) {
  const auto& Rp = placement.rotationMatrix();
  if (type == JointType::prismatic)
    return SE3<S>(placement.rotation(), placement.translation() + Rp.col(2) * qi);
  S s, c;
  sinCos(qi, s, c);
  typename SE3<S>::Matrix3 R;
  R.col(0) = c * Rp.col(0) + s * Rp.col(1);
  R.col(1) = c * Rp.col(1) - s * Rp.col(0);
  R.col(2) = Rp.col(2);
  return SE3<S>(SO3<S>::fromMatrixUnchecked(R), placement.translation());
}

/// liMi only: what the dynamics recursions need.
template <class S>
inline void updateLocalPlacement(const Model<S>& model, Data<S>& data, int i, S qi) {
  const auto k = std::size_t(i);
  data.liMi[k] = jointPlacement(model.joint_placements[k], model.joint_types[k], qi);
}

/// liMi and oMi.
template <class S>
inline void updatePlacement(const Model<S>& model, Data<S>& data, int i, S qi) {
  updateLocalPlacement(model, data, i, qi);
  const auto k = std::size_t(i);
  const int parent = model.parents[k];
  data.oMi[k] = parent > 0 ? data.oMi[std::size_t(parent)] * data.liMi[k] : data.liMi[k];
}

/// v x (S qd) for a joint moving along or about local z, without the zero multiplications.
template <class S>
inline Vector6<S> crossJointVelocity(const Vector6<S>& v, JointType type, S qd) {
  Vector6<S> r;
  if (type == JointType::revolute) {
    // [w x (0,0,0) + v x (0,0,qd); w x (0,0,qd)]
    r << v(1) * qd, -v(0) * qd, S(0), v(4) * qd, -v(3) * qd, S(0);
  } else {
    // [w x (0,0,qd); 0]
    r << v(4) * qd, -v(3) * qd, S(0), S(0), S(0), S(0);
  }
  return r;
}

}  // namespace detail

template <class S>
SE3<S> jointTransform(JointType type, S qi) {
  return detail::jointPlacement(SE3<S>(), type, qi);
}

template <class S>
void forwardKinematics(const Model<S>& model, Data<S>& data,
                       const Eigen::Ref<const typename Model<S>::VectorX>& q) {
  detail::checkData(model, data, "forwardKinematics");
  detail::checkSize(q.size(), model.nq, "forwardKinematics", "q");
  for (int i = 1; i < model.njoints; ++i) detail::updatePlacement(model, data, i, q(i - 1));
}

template <class S>
void forwardKinematics(const Model<S>& model, Data<S>& data,
                       const Eigen::Ref<const typename Model<S>::VectorX>& q,
                       const Eigen::Ref<const typename Model<S>::VectorX>& v) {
  detail::checkData(model, data, "forwardKinematics");
  detail::checkSize(q.size(), model.nq, "forwardKinematics", "q");
  detail::checkSize(v.size(), model.nv, "forwardKinematics", "v");
  for (int i = 1; i < model.njoints; ++i) {
    const auto k = std::size_t(i);
    detail::updatePlacement(model, data, i, q(i - 1));
    data.v[k] = detail::jointMotionSubspace(model.joint_types[k], v(i - 1));
    const int parent = model.parents[k];
    if (parent > 0) data.v[k] += actInvMotion(data.liMi[k], data.v[std::size_t(parent)]);
  }
}

template <class S>
void forwardKinematics(const Model<S>& model, Data<S>& data,
                       const Eigen::Ref<const typename Model<S>::VectorX>& q,
                       const Eigen::Ref<const typename Model<S>::VectorX>& v,
                       const Eigen::Ref<const typename Model<S>::VectorX>& a) {
  detail::checkData(model, data, "forwardKinematics");
  detail::checkSize(q.size(), model.nq, "forwardKinematics", "q");
  detail::checkSize(v.size(), model.nv, "forwardKinematics", "v");
  detail::checkSize(a.size(), model.nv, "forwardKinematics", "a");
  for (int i = 1; i < model.njoints; ++i) {
    const auto k = std::size_t(i);
    detail::updatePlacement(model, data, i, q(i - 1));
    const Vector6<S> vj = detail::jointMotionSubspace(model.joint_types[k], v(i - 1));
    data.v[k] = vj;
    data.a[k] = detail::jointMotionSubspace(model.joint_types[k], a(i - 1));
    const int parent = model.parents[k];
    if (parent > 0) {
      data.v[k] += actInvMotion(data.liMi[k], data.v[std::size_t(parent)]);
      data.a[k] += actInvMotion(data.liMi[k], data.a[std::size_t(parent)]);
    }
    data.a[k] += detail::crossJointVelocity(data.v[k], model.joint_types[k], v(i - 1));
  }
}

template <class S>
const SE3<S>& updateFramePlacement(const Model<S>& model, Data<S>& data, int frame_id) {
  detail::checkData(model, data, "updateFramePlacement");
  detail::checkFrame(model, frame_id, "updateFramePlacement");
  const Frame<S>& fr = model.frames[std::size_t(frame_id)];
  auto& out = data.oMf[std::size_t(frame_id)];
  out = fr.parent_joint > 0 ? data.oMi[std::size_t(fr.parent_joint)] * fr.placement : fr.placement;
  return out;
}

template <class S>
void updateFramePlacements(const Model<S>& model, Data<S>& data) {
  detail::checkData(model, data, "updateFramePlacements");
  for (std::size_t f = 0; f < model.frames.size(); ++f) updateFramePlacement(model, data, int(f));
}

template <class S>
Vector6<S> frameVelocity(const Model<S>& model, const Data<S>& data, int frame_id, ReferenceFrame reference) {
  detail::checkData(model, data, "frameVelocity");
  detail::checkFrame(model, frame_id, "frameVelocity");
  const Frame<S>& fr = model.frames[std::size_t(frame_id)];
  if (fr.parent_joint == 0) return Vector6<S>::Zero();
  const Vector6<S> v_local = actInvMotion(fr.placement, data.v[std::size_t(fr.parent_joint)]);
  if (reference == ReferenceFrame::local) return v_local;
  const SE3<S> oMf = data.oMi[std::size_t(fr.parent_joint)] * fr.placement;
  if (reference == ReferenceFrame::world) return actMotion(oMf, v_local);
  return actMotion(SE3<S>(oMf.rotation(), Eigen::Matrix<S, 3, 1>::Zero()), v_local);
}

template <class S>
void computeJointJacobians(const Model<S>& model, Data<S>& data,
                           const Eigen::Ref<const typename Model<S>::VectorX>& q) {
  detail::checkData(model, data, "computeJointJacobians");
  detail::checkSize(q.size(), model.nq, "computeJointJacobians", "q");
  forwardKinematics(model, data, q);
  computeJointJacobians(model, data);
}

template <class S>
void computeJointJacobians(const Model<S>& model, Data<S>& data) {
  detail::checkData(model, data, "computeJointJacobians");
  for (int i = 1; i < model.njoints; ++i) {
    const auto k = std::size_t(i);
    data.J.col(i - 1) = detail::worldMotionSubspace(data.oMi[k], model.joint_types[k]);
  }
}

template <class S>
void updateGlobalPlacements(const Model<S>& model, Data<S>& data) {
  detail::checkData(model, data, "updateGlobalPlacements");
  for (int i = 1; i < model.njoints; ++i) {
    const auto k = std::size_t(i);
    const int parent = model.parents[k];
    data.oMi[k] = parent > 0 ? data.oMi[std::size_t(parent)] * data.liMi[k] : data.liMi[k];
  }
}

template <class S>
void computeJointJacobiansTimeVariation(const Model<S>& model, Data<S>& data,
                                        const Eigen::Ref<const typename Model<S>::VectorX>& q,
                                        const Eigen::Ref<const typename Model<S>::VectorX>& v) {
  detail::checkData(model, data, "computeJointJacobiansTimeVariation");
  detail::checkSize(q.size(), model.nq, "computeJointJacobiansTimeVariation", "q");
  detail::checkSize(v.size(), model.nv, "computeJointJacobiansTimeVariation", "v");
  forwardKinematics(model, data, q, v);
  for (int i = 1; i < model.njoints; ++i) {
    const auto k = std::size_t(i);
    const Vector6<S> Si = detail::worldMotionSubspace(data.oMi[k], model.joint_types[k]);
    data.J.col(i - 1) = Si;
    // d/dt of a world Jacobian column: the world velocity of its body crossed with it.
    data.dJ.col(i - 1) = crossMotion(actMotion(data.oMi[k], data.v[k]), Si);
  }
}

namespace detail {

/// Copies the supporting columns of a world-frame matrix, zeroes the others.
template <class S>
void supportingColumns(const Model<S>& model, int joint, const Eigen::Matrix<S, 6, Eigen::Dynamic>& world,
                       JacobianRef<S> out) {
  out.setZero();
  for (int j = joint; j > 0; j = model.parents[std::size_t(j)]) out.col(j - 1) = world.col(j - 1);
}

}  // namespace detail

template <class S>
void frameJacobian(const Model<S>& model, Data<S>& data, int frame_id, ReferenceFrame reference,
                   JacobianRef<S> J) {
  detail::checkData(model, data, "frameJacobian");
  detail::checkFrame(model, frame_id, "frameJacobian");
  detail::checkSize(J.cols(), model.nv, "frameJacobian", "J (columns)");
  const Frame<S>& fr = model.frames[std::size_t(frame_id)];
  detail::supportingColumns(model, fr.parent_joint, data.J, J);
  if (reference == ReferenceFrame::world) return;
  const SE3<S>& oMf = updateFramePlacement(model, data, frame_id);
  const SE3<S> to_frame =
      reference == ReferenceFrame::local ? oMf.inverse() : SE3<S>(SO3<S>(), -oMf.translation());
  for (int j = fr.parent_joint; j > 0; j = model.parents[std::size_t(j)])
    J.col(j - 1) = actMotion(to_frame, Vector6<S>(J.col(j - 1)));
}

template <class S>
void frameJacobianTimeVariation(const Model<S>& model, Data<S>& data, int frame_id, ReferenceFrame reference,
                                JacobianRef<S> dJ) {
  detail::checkData(model, data, "frameJacobianTimeVariation");
  detail::checkFrame(model, frame_id, "frameJacobianTimeVariation");
  detail::checkSize(dJ.cols(), model.nv, "frameJacobianTimeVariation", "dJ (columns)");
  const Frame<S>& fr = model.frames[std::size_t(frame_id)];
  detail::supportingColumns(model, fr.parent_joint, data.dJ, dJ);
  if (reference == ReferenceFrame::world || fr.parent_joint == 0) return;
  const SE3<S>& oMf = updateFramePlacement(model, data, frame_id);
  const Vector6<S> v_world =
      actMotion(data.oMi[std::size_t(fr.parent_joint)], data.v[std::size_t(fr.parent_joint)]);
  if (reference == ReferenceFrame::local) {
    // J_L = Ad(oMf^-1) J_W, so dJ_L = Ad(oMf^-1) dJ_W - v_L x J_L.
    const SE3<S> fMo = oMf.inverse();
    const Vector6<S> v_local = actMotion(fMo, v_world);
    for (int j = fr.parent_joint; j > 0; j = model.parents[std::size_t(j)]) {
      const Vector6<S> Jl = actMotion(fMo, Vector6<S>(data.J.col(j - 1)));
      dJ.col(j - 1) = actMotion(fMo, Vector6<S>(dJ.col(j - 1))) - crossMotion(v_local, Jl);
    }
    return;
  }
  // Local-world-aligned: J = [v - p x w; w], so dJ = [dv - p x dw - pdot x w; dw].
  const auto& p = oMf.translation();
  const Eigen::Matrix<S, 3, 1> pdot = v_world.template head<3>() + v_world.template tail<3>().cross(p);
  for (int j = fr.parent_joint; j > 0; j = model.parents[std::size_t(j)]) {
    const Vector6<S> col = dJ.col(j - 1);
    const auto w = data.J.col(j - 1).template tail<3>();
    dJ.col(j - 1).template head<3>() =
        col.template head<3>() - p.cross(col.template tail<3>()) - pdot.cross(w);
  }
}

}  // namespace poseservo::robot
