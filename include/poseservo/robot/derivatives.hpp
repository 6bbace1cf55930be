#pragma once
/// Analytic derivatives of inverse and forward dynamics.
///
/// RNEA derivatives are computed in the world frame: moving q_k rigidly moves the subtree of
/// joint k by the screw S_k, so each derivative is a covariant term (which cancels against the
/// derivative of S_i) plus corrections from the parent's velocity and acceleration that do not
/// move. With composite sums over subtrees (inertia, momentum, (v x*) I and I (v x)) every entry
/// costs a few 6-vector dot products: O(n^2) with a small constant.
/// ABA derivatives follow: d ddq = -M^-1 d tau (at ddq = ABA), d ddq / d tau = M^-1.
///
/// The products I (v x) enter only as C + C^T, which is [0, p^; -p^, B] with p the linear
/// momentum and B a symmetric 3x3 block: its subtree sums cost 9 numbers, not 36.
/// computeABADerivatives runs no ABA: the passes at a = 0 give b(q, v) and M, ddq = M^-1 (tau - b)
/// from the inverse it needs anyway, and since the accelerations and forces are linear in a the
/// passes move to a = ddq by da_k = da_parent + S_k ddq_k and, per subtree,
/// d F_k = Ic_k da_k + sum over the strict subtree j of Ic_j S_j ddq_j.

#include "poseservo/robot/dynamics.hpp"

namespace poseservo::robot {

/// data.dtau_dq, data.dtau_dv and data.M (= d tau / d a, armature included); also data.tau.
template <class S>
void computeRNEADerivatives(const Model<S>& model, Data<S>& data, const VectorXRef<S>& q,
                            const VectorXRef<S>& v, const VectorXRef<S>& a);
/// data.ddq, data.ddq_dq, data.ddq_dv, data.Minv (= d ddq / d tau), data.M; also data.dtau_dq,
/// data.dtau_dv, data.tau (= tau) and the world placements data.oMi.
template <class S>
void computeABADerivatives(const Model<S>& model, Data<S>& data, const VectorXRef<S>& q,
                           const VectorXRef<S>& v, const VectorXRef<S>& tau);
/// data.g = g(q) and data.dg_dq = d g / d q (= computeRNEADerivatives' dtau_dq at v = a = 0):
/// one pass over masses and first moments, no velocity or inertia terms.
template <class S>
void computeGeneralizedGravityDerivatives(const Model<S>& model, Data<S>& data, const VectorXRef<S>& q);
/// The same at the placements already in data.oMi (after forwardKinematics).
template <class S>
void computeGeneralizedGravityDerivatives(const Model<S>& model, Data<S>& data);
/// data.J (the joint Jacobians, as computeJointJacobians) from the world joint axes data.oS that
/// computeRNEADerivatives, computeABADerivatives or computeABADerivativesAt left, instead of
/// forming them again from the placements.
template <class S>
void jointJacobiansFromDerivatives(const Model<S>& model, Data<S>& data);
/// d g / d q alone, from the subtree masses and first moments that computeGeneralizedGravity
/// left in data at the same placements (a cost's derivatives after its residual).
template <class S>
void computeGeneralizedGravityDerivativesFromGravity(const Model<S>& model, Data<S>& data);
/// The same derivatives when ddq = ABA(q, v, tau) is already known (skips the ABA pass).
template <class S>
void computeABADerivativesAt(const Model<S>& model, Data<S>& data, const VectorXRef<S>& q,
                             const VectorXRef<S>& v, const VectorXRef<S>& ddq);

}  // namespace poseservo::robot

#include "poseservo/robot/derivatives.hxx"

namespace poseservo::robot {
// Compiled once in src/robot/algorithms.cpp.
extern template void computeRNEADerivatives<double>(const Modeld&, Datad&, const VectorXRef<double>&,
                                                    const VectorXRef<double>&, const VectorXRef<double>&);
extern template void computeGeneralizedGravityDerivatives<double>(const Modeld&, Datad&,
                                                                  const VectorXRef<double>&);
extern template void computeGeneralizedGravityDerivatives<double>(const Modeld&, Datad&);
extern template void computeGeneralizedGravityDerivativesFromGravity<double>(const Modeld&, Datad&);
extern template void jointJacobiansFromDerivatives<double>(const Modeld&, Datad&);
extern template void computeABADerivatives<double>(const Modeld&, Datad&, const VectorXRef<double>&,
                                                   const VectorXRef<double>&, const VectorXRef<double>&);
extern template void computeABADerivativesAt<double>(const Modeld&, Datad&, const VectorXRef<double>&,
                                                     const VectorXRef<double>&, const VectorXRef<double>&);
}  // namespace poseservo::robot
