#pragma once
/// Inverse and forward dynamics (Featherstone's recursive algorithms) and energies.
/// The equation of motion is (M(q) + diag(armature)) ddq + b(q, v) = tau, with b = C(q, v) v + g(q).
/// Joint damping and friction are not part of it: the caller adds them to tau (the control
/// layer's actuation model does).

#include <type_traits>

#include "poseservo/robot/model.hpp"

namespace poseservo::robot {

/// A read-only vector argument (S is deduced from the model, not from the vector).
template <class S>
using VectorXRef = Eigen::Ref<const Eigen::Matrix<std::type_identity_t<S>, Eigen::Dynamic, 1>>;

/// Inverse dynamics (RNEA): tau = M ddq + b. Result in data.tau.
template <class S>
const typename Data<S>::VectorX& rnea(const Model<S>& model, Data<S>& data, const VectorXRef<S>& q,
                                      const VectorXRef<S>& v, const VectorXRef<S>& a);
/// b(q, v) = C v + g. Result in data.nle.
template <class S>
const typename Data<S>::VectorX& nonLinearEffects(const Model<S>& model, Data<S>& data,
                                                  const VectorXRef<S>& q, const VectorXRef<S>& v);
/// g(q). Result in data.g.
template <class S>
const typename Data<S>::VectorX& computeGeneralizedGravity(const Model<S>& model, Data<S>& data,
                                                           const VectorXRef<S>& q);
/// g at the placements already in data.oMi (after forwardKinematics). Result in data.g.
template <class S>
const typename Data<S>::VectorX& computeGeneralizedGravity(const Model<S>& model, Data<S>& data);
/// Joint-space inertia matrix (CRBA), armature included, full symmetric. Result in data.M.
template <class S>
const typename Data<S>::MatrixX& crba(const Model<S>& model, Data<S>& data, const VectorXRef<S>& q);
/// Forward dynamics (ABA): ddq = M^-1 (tau - b). Result in data.ddq.
template <class S>
const typename Data<S>::VectorX& aba(const Model<S>& model, Data<S>& data, const VectorXRef<S>& q,
                                     const VectorXRef<S>& v, const VectorXRef<S>& tau);
/// M^-1 (Cholesky of the CRBA matrix). Result in data.Minv.
template <class S>
const typename Data<S>::MatrixX& computeMinverse(const Model<S>& model, Data<S>& data,
                                                 const VectorXRef<S>& q);

/// 1/2 v^T M v (armature included).
template <class S>
S kineticEnergy(const Model<S>& model, Data<S>& data, const VectorXRef<S>& q, const VectorXRef<S>& v);
/// -sum_i m_i g . c_i (zero at the world origin).
template <class S>
S potentialEnergy(const Model<S>& model, Data<S>& data, const VectorXRef<S>& q);

}  // namespace poseservo::robot

#include "poseservo/robot/dynamics.hxx"

namespace poseservo::robot {
// Compiled once in src/robot/algorithms.cpp.
extern template const Eigen::VectorXd& rnea<double>(const Modeld&, Datad&, const VectorXRef<double>&,
                                                    const VectorXRef<double>&, const VectorXRef<double>&);
extern template const Eigen::VectorXd& nonLinearEffects<double>(const Modeld&, Datad&,
                                                                const VectorXRef<double>&,
                                                                const VectorXRef<double>&);
extern template const Eigen::VectorXd& computeGeneralizedGravity<double>(const Modeld&, Datad&,
                                                                         const VectorXRef<double>&);
extern template const Eigen::VectorXd& computeGeneralizedGravity<double>(const Modeld&, Datad&);
extern template const Eigen::MatrixXd& crba<double>(const Modeld&, Datad&, const VectorXRef<double>&);
extern template const Eigen::VectorXd& aba<double>(const Modeld&, Datad&, const VectorXRef<double>&,
                                                   const VectorXRef<double>&, const VectorXRef<double>&);
extern template const Eigen::MatrixXd& computeMinverse<double>(const Modeld&, Datad&,
                                                               const VectorXRef<double>&);
extern template double kineticEnergy<double>(const Modeld&, Datad&, const VectorXRef<double>&,
                                             const VectorXRef<double>&);
extern template double potentialEnergy<double>(const Modeld&, Datad&, const VectorXRef<double>&);
}  // namespace poseservo::robot
