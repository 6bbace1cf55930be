#pragma once
// Template bodies of Model and Data. Included by model.hpp.

#include "poseservo/core/error.hpp"

namespace poseservo::robot {

template <class S>
int Model<S>::jointId(const std::string& n) const {
  for (int i = 1; i < njoints; ++i)
    if (joint_names[std::size_t(i)] == n) return i;
  std::string known;
  for (int i = 1; i < njoints; ++i) known += (i > 1 ? ", " : "") + joint_names[std::size_t(i)];
  throw InputError({name, -1, "joint '" + n + "'"}, "no such movable joint (known: " + known + ")");
}

template <class S>
bool Model<S>::hasFrame(const std::string& n) const {
  for (const auto& fr : frames)
    if (fr.name == n) return true;
  return false;
}

template <class S>
int Model<S>::frameId(const std::string& n) const {
  for (std::size_t i = 0; i < frames.size(); ++i)
    if (frames[i].name == n) return int(i);
  std::string known;
  for (const auto& fr : frames) known += (known.empty() ? "" : ", ") + fr.name;
  throw InputError({name, -1, "frame '" + n + "'"}, "no such frame (known: " + known + ")");
}

template <class S>
int Model<S>::addFrame(const std::string& n, const std::string& parent, const SE3<S>& X_parent_frame) {
  if (hasFrame(n)) throw InvalidArgument("Model::addFrame: a frame named '" + n + "' already exists");
  X_parent_frame.requireFinite(("Model::addFrame('" + n + "')").c_str());
  const Frame<S>& p = frames[std::size_t(frameId(parent))];
  frames.push_back({n, p.parent_joint, p.placement * X_parent_frame, FrameType::operational});
  return int(frames.size()) - 1;
}

template <class S>
template <class T>
Model<T> Model<S>::cast() const {
  Model<T> m;
  m.name = name;
  m.nq = nq;
  m.nv = nv;
  m.njoints = njoints;
  m.parents = parents;
  m.joint_types = joint_types;
  m.joint_names = joint_names;
  m.subtree_last = subtree_last;
  m.joint_placements.clear();
  m.inertias.clear();
  for (const auto& X : joint_placements) m.joint_placements.push_back(X.template cast<T>());
  for (const auto& I : inertias) m.inertias.push_back(I.template cast<T>());
  m.lower_position_limit = lower_position_limit.template cast<T>();
  m.upper_position_limit = upper_position_limit.template cast<T>();
  m.velocity_limit = velocity_limit.template cast<T>();
  m.effort_limit = effort_limit.template cast<T>();
  m.damping = damping.template cast<T>();
  m.friction = friction.template cast<T>();
  m.armature = armature.template cast<T>();
  for (const auto& fr : frames)
    m.frames.push_back({fr.name, fr.parent_joint, fr.placement.template cast<T>(), fr.type});
  m.gravity = gravity.template cast<T>();
  return m;
}

template <class S>
Data<S>::Data(const Model<S>& model) {
  const auto nj = std::size_t(model.njoints);
  const Eigen::Index nv = model.nv;
  liMi.assign(nj, SE3<S>());
  oMi.assign(nj, SE3<S>());
  oMf.assign(model.frames.size(), SE3<S>());
  v.assign(nj, Vector6<S>::Zero());
  a.assign(nj, Vector6<S>::Zero());
  f.assign(nj, Vector6<S>::Zero());
  J = Matrix6X::Zero(6, nv);
  dJ = Matrix6X::Zero(6, nv);
  tau = VectorX::Zero(nv);
  ddq = VectorX::Zero(nv);
  nle = VectorX::Zero(nv);
  g = VectorX::Zero(nv);
  M = MatrixX::Zero(nv, nv);
  Minv = MatrixX::Zero(nv, nv);
  dtau_dq = MatrixX::Zero(nv, nv);
  dtau_dv = MatrixX::Zero(nv, nv);
  ddq_dq = MatrixX::Zero(nv, nv);
  ddq_dv = MatrixX::Zero(nv, nv);
  dg_dq = MatrixX::Zero(nv, nv);
  Ycrb.assign(nj, Inertia<S>());
  Yaba.assign(nj, Matrix6<S>::Zero());
  pA.assign(nj, Vector6<S>::Zero());
  c.assign(nj, Vector6<S>::Zero());
  U.assign(nj, Vector6<S>::Zero());
  D = VectorX::Zero(nv);
  u = VectorX::Zero(nv);
  for (auto* vec : {&Fcrb, &oS, &ov, &oa, &of, &oh, &rI, &rC}) vec->assign(nj, Vector6<S>::Zero());
  oB.assign(nj, Eigen::Matrix<S, 3, 3>::Zero());
  oH.assign(nj, Eigen::Matrix<S, 3, 1>::Zero());
  Mc = VectorX::Zero(nv);
  L = MatrixX::Zero(nv, nv);
}

}  // namespace poseservo::robot
