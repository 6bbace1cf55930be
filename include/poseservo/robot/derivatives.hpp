#pragma once
/// Analytic derivatives of inverse and forward dynamics.
///
/// RNEA derivatives are computed in the world frame: moving q_k rigidly moves the subtree of
/// joint k by the screw S_k, so each derivative is a covariant term (which cancels against the
/// derivative of S_i) plus corrections from the parent's velocity and acceleration that do not
/// move. With composite sums over subtrees (inertia, momentum, (v x*) I and I (v x)) every entry
/// costs a few 6-vector dot products: O(n^2) with a small constant.
/// ABA derivatives follow: d ddq = -M^-1 d tau (at ddq = ABA), d ddq / d tau = M^-1.

#include "poseservo/robot/dynamics.hpp"

namespace poseservo::robot {

/// data.dtau_dq, data.dtau_dv and data.M (= d tau / d a, armature included); also data.tau.
template <class S>
void computeRNEADerivatives(const Model<S>& model, Data<S>& data, const VectorXRef<S>& q,
                            const VectorXRef<S>& v, const VectorXRef<S>& a);
/// data.ddq, data.ddq_dq, data.ddq_dv, data.Minv (= d ddq / d tau), data.M.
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
extern template void computeABADerivatives<double>(const Modeld&, Datad&, const VectorXRef<double>&,
                                                   const VectorXRef<double>&, const VectorXRef<double>&);
extern template void computeABADerivativesAt<double>(const Modeld&, Datad&, const VectorXRef<double>&,
                                                     const VectorXRef<double>&, const VectorXRef<double>&);
}  // namespace poseservo::robot
