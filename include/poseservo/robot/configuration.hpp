#pragma once
/// Configuration-space operations. Every joint of today's models is one-dimensional and
/// Euclidean (q_next = q + v); the functions go through the model so that joints living on a
/// manifold (spherical, free-flyer, continuous as cos/sin) can be added without touching callers.

#include <random>

#include "poseservo/robot/model.hpp"

namespace poseservo::robot {

/// q (+) v: the configuration reached from q by moving with velocity v for unit time.
template <class S>
typename Model<S>::VectorX integrate(const Model<S>& model,
                                     const Eigen::Ref<const typename Model<S>::VectorX>& q,
                                     const Eigen::Ref<const typename Model<S>::VectorX>& v) {
  (void)model;
  return q + v;
}

/// q1 (-) q0: the velocity that takes q0 to q1 in unit time.
template <class S>
typename Model<S>::VectorX difference(const Model<S>& model,
                                      const Eigen::Ref<const typename Model<S>::VectorX>& q0,
                                      const Eigen::Ref<const typename Model<S>::VectorX>& q1) {
  (void)model;
  return q1 - q0;
}

/// q (+) v into `out` (nq entries, written in place: no allocation).
template <class S>
void integrateInto(const Model<S>& model, const Eigen::Ref<const typename Model<S>::VectorX>& q,
                   const Eigen::Ref<const typename Model<S>::VectorX>& v,
                   Eigen::Ref<typename Model<S>::VectorX> out) {
  (void)model;
  out = q + v;
}

/// q1 (-) q0 into `out` (nv entries, written in place: no allocation).
template <class S>
void differenceInto(const Model<S>& model, const Eigen::Ref<const typename Model<S>::VectorX>& q0,
                    const Eigen::Ref<const typename Model<S>::VectorX>& q1,
                    Eigen::Ref<typename Model<S>::VectorX> out) {
  (void)model;
  out = q1 - q0;
}

/// Jacobians of integrate w.r.t. q and v (identity for Euclidean joints), nv x nv.
template <class S>
typename Data<S>::MatrixX integrateJacobian(const Model<S>& model) {
  return Data<S>::MatrixX::Identity(model.nv, model.nv);
}

/// The zero configuration, moved inside the position limits where zero is outside them.
template <class S>
typename Model<S>::VectorX neutralConfiguration(const Model<S>& model) {
  using VectorX = typename Model<S>::VectorX;
  return VectorX::Zero(model.nq).cwiseMax(model.lower_position_limit).cwiseMin(model.upper_position_limit);
}

/// Uniform within the position limits (within [-pi, pi] for unlimited joints).
template <class S, class Rng>
typename Model<S>::VectorX randomConfiguration(const Model<S>& model, Rng& rng) {
  typename Model<S>::VectorX q(model.nq);
  for (int i = 0; i < model.nq; ++i) {
    const double lo = std::max(double(model.lower_position_limit(i)), -3.14159265358979);
    const double hi = std::min(double(model.upper_position_limit(i)), 3.14159265358979);
    q(i) = S(std::uniform_real_distribution<double>(lo, hi)(rng));
  }
  return q;
}

}  // namespace poseservo::robot
