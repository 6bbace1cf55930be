#pragma once
/// Forward kinematics, frame placements, frame velocities, frame Jacobians and their time
/// derivatives. Results are written into Data; the functions return references into it.

#include <type_traits>

#include "poseservo/robot/model.hpp"

namespace poseservo::robot {

/// A writable 6 x nv output (S is deduced from the model).
template <class S>
using JacobianRef = Eigen::Ref<Eigen::Matrix<std::type_identity_t<S>, 6, Eigen::Dynamic>>;

/// The motion of joint i at position qi: X_{joint at q=0, joint at qi}.
template <class S>
SE3<S> jointTransform(JointType type, S qi);

/// Placements liMi, oMi.
template <class S>
void forwardKinematics(const Model<S>& model, Data<S>& data,
                       const Eigen::Ref<const typename Model<S>::VectorX>& q);
/// Placements and body velocities data.v (joint frames).
template <class S>
void forwardKinematics(const Model<S>& model, Data<S>& data,
                       const Eigen::Ref<const typename Model<S>::VectorX>& q,
                       const Eigen::Ref<const typename Model<S>::VectorX>& v);
/// Placements, body velocities and accelerations data.a (without gravity).
template <class S>
void forwardKinematics(const Model<S>& model, Data<S>& data,
                       const Eigen::Ref<const typename Model<S>::VectorX>& q,
                       const Eigen::Ref<const typename Model<S>::VectorX>& v,
                       const Eigen::Ref<const typename Model<S>::VectorX>& a);

/// World placements oMi from the local ones already in data.liMi (after aba, rnea or crba at the
/// same q): forwardKinematics without the trigonometry.
template <class S>
void updateGlobalPlacements(const Model<S>& model, Data<S>& data);

/// data.oMf for every frame (after forwardKinematics).
template <class S>
void updateFramePlacements(const Model<S>& model, Data<S>& data);
/// One frame's placement in the world (after forwardKinematics); also stored in data.oMf.
template <class S>
const SE3<S>& updateFramePlacement(const Model<S>& model, Data<S>& data, int frame_id);

/// Velocity of a frame (after forwardKinematics with v).
template <class S>
Vector6<S> frameVelocity(const Model<S>& model, const Data<S>& data, int frame_id, ReferenceFrame reference);

/// World Jacobian data.J (6 x nv) and placements, at q.
template <class S>
void computeJointJacobians(const Model<S>& model, Data<S>& data,
                           const Eigen::Ref<const typename Model<S>::VectorX>& q);
/// World Jacobian data.J from the placements already in data.oMi (after forwardKinematics).
template <class S>
void computeJointJacobians(const Model<S>& model, Data<S>& data);
/// data.J and data.dJ (its time derivative) at (q, v); also body velocities.
template <class S>
void computeJointJacobiansTimeVariation(const Model<S>& model, Data<S>& data,
                                        const Eigen::Ref<const typename Model<S>::VectorX>& q,
                                        const Eigen::Ref<const typename Model<S>::VectorX>& v);

/// Jacobian of a frame (after computeJointJacobians): velocity = J v, columns of joints that do
/// not move the frame are zero. J must be 6 x nv.
template <class S>
void frameJacobian(const Model<S>& model, Data<S>& data, int frame_id, ReferenceFrame reference,
                   JacobianRef<S> J);
/// Time derivative of frameJacobian (after computeJointJacobiansTimeVariation).
template <class S>
void frameJacobianTimeVariation(const Model<S>& model, Data<S>& data, int frame_id, ReferenceFrame reference,
                                JacobianRef<S> dJ);

}  // namespace poseservo::robot

#include "poseservo/robot/kinematics.hxx"

namespace poseservo::robot {
// Compiled once in src/robot/algorithms.cpp.
extern template void forwardKinematics<double>(const Modeld&, Datad&,
                                               const Eigen::Ref<const Eigen::VectorXd>&);
extern template void forwardKinematics<double>(const Modeld&, Datad&,
                                               const Eigen::Ref<const Eigen::VectorXd>&,
                                               const Eigen::Ref<const Eigen::VectorXd>&);
extern template void forwardKinematics<double>(const Modeld&, Datad&,
                                               const Eigen::Ref<const Eigen::VectorXd>&,
                                               const Eigen::Ref<const Eigen::VectorXd>&,
                                               const Eigen::Ref<const Eigen::VectorXd>&);
extern template void updateGlobalPlacements<double>(const Modeld&, Datad&);
extern template void updateFramePlacements<double>(const Modeld&, Datad&);
extern template const SE3d& updateFramePlacement<double>(const Modeld&, Datad&, int);
extern template Vector6<double> frameVelocity<double>(const Modeld&, const Datad&, int, ReferenceFrame);
extern template void computeJointJacobians<double>(const Modeld&, Datad&,
                                                   const Eigen::Ref<const Eigen::VectorXd>&);
extern template void computeJointJacobians<double>(const Modeld&, Datad&);
extern template void computeJointJacobiansTimeVariation<double>(const Modeld&, Datad&,
                                                                const Eigen::Ref<const Eigen::VectorXd>&,
                                                                const Eigen::Ref<const Eigen::VectorXd>&);
extern template void frameJacobian<double>(const Modeld&, Datad&, int, ReferenceFrame, JacobianRef<double>);
extern template void frameJacobianTimeVariation<double>(const Modeld&, Datad&, int, ReferenceFrame,
                                                        JacobianRef<double>);
}  // namespace poseservo::robot
