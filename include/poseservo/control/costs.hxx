#pragma once
// Template bodies of costs.hpp.

#include "poseservo/core/error.hpp"
#include "poseservo/robot/configuration.hpp"
#include "poseservo/robot/derivatives.hpp"

namespace poseservo::control {

template <class S>
CostModel<S>::CostModel(const robot::Model<S>& model, int nu, VectorX<S> weights, ResidualStructure structure)
    : model_(model), nu_(nu), structure_(structure) {
  setWeights(weights);
  require(!structure.Rx_identity || (nr() == 2 * model.nv && structure.q && structure.v),
          "CostModel: an identity Rx needs ", 2 * model.nv, " residuals that depend on q and v");
  require(!structure.Ru_identity || (nr() == nu && structure.u), "CostModel: an identity Ru needs ", nu,
          " residuals that depend on u");
}

template <class S>
void CostModel<S>::setWeights(const VectorX<S>& w) {
  require(w.allFinite() && (w.array() >= S(0)).all(), "cost weights must be finite and >= 0, got ",
          w.transpose());
  weights_ = w;
}

template <class S>
void CostModel<S>::calc(CostData<S>& d, robot::Data<S>& rd, const VectorX<S>& x, const VectorX<S>& u) const {
  residual(d, rd, x, u);
  d.cost = S(0.5) * d.r.dot(weights_.cwiseProduct(d.r));
}

template <class S>
void CostModel<S>::calcDiff(CostData<S>& d, robot::Data<S>& rd, const VectorX<S>& x,
                            const VectorX<S>& u) const {
  d.Lx.setZero();
  d.Lu.setZero();
  d.Lxx.setZero();
  d.Lxu.setZero();
  d.Luu.setZero();
  calcDiffAdd(d, rd, x, u, S(1), d.Lx, d.Lu, d.Lxx, d.Lxu, d.Luu);
}

namespace detail {
/// Lx += Rx^T Wr, Lxx += Rx^T WRx with WRx = diag(w) Rx, on the `nc` columns of the state that
/// the residual depends on (from column c0; Rx and WRx are nr x ndx, Lxx ndx x ndx). NR = nr
/// and NC = nc at compile time (the Panda's frame and gravity costs: 6 or 7 by 7) or Dynamic;
/// with fixed sizes the coefficient-based products have their loops known to the compiler.
template <int NR, int NC, class S>
void addGaussNewtonState(const MatrixX<S>& Rx, const VectorX<S>& w, const VectorX<S>& Wr, Eigen::Index c0,
                         Eigen::Index nc, MatrixX<S>& WRx, VectorX<S>& Lx, MatrixX<S>& Lxx) {
  const Eigen::Index nr = Rx.rows(), ndx = Lxx.rows();
  const Eigen::Map<const Eigen::Matrix<S, NR, NC>> R(Rx.data() + c0 * nr, nr, nc);
  Eigen::Map<Eigen::Matrix<S, NR, NC>> WR(WRx.data() + c0 * nr, nr, nc);
  const Eigen::Map<const Eigen::Matrix<S, NR, 1>> wr(Wr.data(), nr);
  Eigen::Map<Eigen::Matrix<S, NC, NC>, 0, Eigen::OuterStride<>> H(Lxx.data() + c0 * ndx + c0, nc, nc,
                                                                  Eigen::OuterStride<>(ndx));
  WR.noalias() = Eigen::Map<const Eigen::Matrix<S, NR, 1>>(w.data(), nr).asDiagonal() * R;
  Eigen::Map<Eigen::Matrix<S, NC, 1>>(Lx.data() + c0, nc).noalias() += R.transpose().lazyProduct(wr);
  H.noalias() += R.transpose().lazyProduct(WR);
}
}  // namespace detail

template <class S>
void CostModel<S>::calcDiffAdd(CostData<S>& d, robot::Data<S>& rd, const VectorX<S>& x, const VectorX<S>& u,
                               S weight, VectorX<S>& Lx, VectorX<S>& Lu, MatrixX<S>& Lxx, MatrixX<S>& Lxu,
                               MatrixX<S>& Luu) const {
  residualDiff(d, rd, x, u);
  const ResidualStructure& s = structure_;
  const int nv = model_.nv;
  d.Wr = weight * weights_.cwiseProduct(d.r);
  // The columns of Rx that can be non-zero: q and v are adjacent, so they form one range.
  const int x0 = s.q ? 0 : nv;
  const int nxa = (s.q ? nv : 0) + (s.v ? nv : 0);
  if (s.Rx_identity) {
    Lx += d.Wr;
    Lxx.diagonal() += weight * weights_;
  } else if (nxa > 0) {
    d.w = weight * weights_;
    const Eigen::Index nr = d.r.size();
    if (nxa == 7 && nr == 6)
      detail::addGaussNewtonState<6, 7>(d.Rx, d.w, d.Wr, x0, nxa, d.WRx, Lx, Lxx);
    else if (nxa == 7 && nr == 7)
      detail::addGaussNewtonState<7, 7>(d.Rx, d.w, d.Wr, x0, nxa, d.WRx, Lx, Lxx);
    else
      detail::addGaussNewtonState<Eigen::Dynamic, Eigen::Dynamic>(d.Rx, d.w, d.Wr, x0, nxa, d.WRx, Lx, Lxx);
  }
  if (!s.u) return;
  if (s.Ru_identity) {
    Lu += d.Wr;
    Luu.diagonal() += weight * weights_;
    if (s.Rx_identity)
      Lxu.diagonal() += weight * weights_;
    else if (nxa > 0)
      Lxu.middleRows(x0, nxa) += d.WRx.middleCols(x0, nxa).transpose();
    return;
  }
  d.WRu.noalias() = (weight * weights_).asDiagonal() * d.Ru;
  Lu.noalias() += d.Ru.transpose() * d.Wr;
  Luu.noalias() += d.Ru.transpose() * d.WRu;
  if (s.Rx_identity)
    Lxu += d.WRu;
  else if (nxa > 0)
    Lxu.middleRows(x0, nxa).noalias() += d.Rx.middleCols(x0, nxa).transpose() * d.WRu;
}

// ---- frame placement ----

template <class S>
FramePlacementCost<S>::FramePlacementCost(const robot::Model<S>& model, int nu, int frame_id,
                                          const SE3<S>& X_ref, VectorX<S> weights)
    : CostModel<S>(model, nu, std::move(weights), {.q = true, .v = false, .u = false}), frame_id_(frame_id) {
  require(this->nr() == 6, "FramePlacementCost: needs 6 weights, got ", this->nr());
  require(frame_id >= 0 && std::size_t(frame_id) < model.frames.size(), "FramePlacementCost: no frame ",
          frame_id);
  setReference(X_ref);
}

template <class S>
void FramePlacementCost<S>::setReference(const SE3<S>& X_ref) {
  X_ref.requireFinite("FramePlacementCost reference");
  X_ref_ = X_ref;
}

template <class S>
void FramePlacementCost<S>::residual(CostData<S>& d, robot::Data<S>& rd, const VectorX<S>&,
                                     const VectorX<S>&) const {
  const SE3<S>& oMf = robot::updateFramePlacement(this->model_, rd, frame_id_);
  d.r = (X_ref_.inverse() * oMf).log();
}

template <class S>
void FramePlacementCost<S>::residualDiff(CostData<S>& d, robot::Data<S>& rd, const VectorX<S>&,
                                         const VectorX<S>&) const {
  // X(q + dq) = X(q) exp(J_local dq), so r(q + dq) = log(exp(r) exp(J dq)) = r + Jr^-1(r) J dq.
  const int nv = this->model_.nv;
  robot::frameJacobian(this->model_, rd, frame_id_, robot::ReferenceFrame::local, d.frame_jacobian);
  d.Rx.leftCols(nv).noalias() =
      SE3<S>::rightJacobianInverse(typename SE3<S>::Vector6(d.r)) * d.frame_jacobian;
  // d.Rx's v columns and d.Ru stay zero from createData().
}

// ---- frame velocity ----

template <class S>
FrameVelocityCost<S>::FrameVelocityCost(const robot::Model<S>& model, int nu, int frame_id,
                                        const robot::Vector6<S>& v_ref, VectorX<S> weights)
    : CostModel<S>(model, nu, std::move(weights), {.q = true, .v = true, .u = false}), frame_id_(frame_id) {
  require(this->nr() == 6, "FrameVelocityCost: needs 6 weights, got ", this->nr());
  require(frame_id >= 0 && std::size_t(frame_id) < model.frames.size(), "FrameVelocityCost: no frame ",
          frame_id);
  setReference(v_ref);
}

template <class S>
void FrameVelocityCost<S>::setReference(const robot::Vector6<S>& v_ref) {
  require(v_ref.allFinite(), "FrameVelocityCost: reference velocity has NaN or infinite entries");
  v_ref_ = v_ref;
}

template <class S>
void FrameVelocityCost<S>::residual(CostData<S>& d, robot::Data<S>& rd, const VectorX<S>& x,
                                    const VectorX<S>&) const {
  const robot::Model<S>& m = this->model_;
  robot::forwardKinematics(m, rd, x.head(m.nq), x.tail(m.nv));  // velocities are this cost's own business
  d.r = robot::frameVelocity(m, rd, frame_id_, robot::ReferenceFrame::local) - v_ref_;
}

template <class S>
void FrameVelocityCost<S>::residualDiff(CostData<S>& d, robot::Data<S>& rd, const VectorX<S>& x,
                                        const VectorX<S>&) const {
  // d v_f / d v = J_local. Moving q_j moves the subtree of j rigidly, so in the frame's axes
  // d v_f / d q_j = v_parent(j) x J_local,j, with v_parent(j) the velocity of j's parent body
  // expressed in the frame (the part of the motion that q_j does not carry along).
  const robot::Model<S>& m = this->model_;
  const int nv = m.nv;
  robot::forwardKinematics(m, rd, x.head(m.nq), x.tail(nv));
  robot::computeJointJacobians(m, rd, x.head(m.nq));
  auto& J = d.frame_jacobian;
  robot::frameJacobian(m, rd, frame_id_, robot::ReferenceFrame::local, J);
  const SE3<S> fMo = rd.oMf[std::size_t(frame_id_)].inverse();
  d.Rx.setZero();
  for (int j = m.frames[std::size_t(frame_id_)].parent_joint; j > 0; j = m.parents[std::size_t(j)]) {
    const int parent = m.parents[std::size_t(j)];
    if (parent == 0) continue;  // the base does not move
    const robot::Vector6<S> v_parent_world =
        robot::actMotion(rd.oMi[std::size_t(parent)], rd.v[std::size_t(parent)]);
    d.Rx.col(j - 1) =
        robot::crossMotion(robot::actMotion(fMo, v_parent_world), robot::Vector6<S>(J.col(j - 1)));
  }
  d.Rx.rightCols(nv) = J;
  d.Ru.setZero();
}

// ---- state ----

template <class S>
StateCost<S>::StateCost(const robot::Model<S>& model, int nu, VectorX<S> x_ref, VectorX<S> weights)
    : CostModel<S>(model, nu, std::move(weights), {.q = true, .v = true, .u = false, .Rx_identity = true}) {
  require(this->nr() == 2 * model.nv, "StateCost: needs ", 2 * model.nv, " weights, got ", this->nr());
  setReference(x_ref);
}

template <class S>
void StateCost<S>::setReference(const VectorX<S>& x_ref) {
  require(x_ref.size() == this->model_.nq + this->model_.nv && x_ref.allFinite(),
          "StateCost: reference must have ", this->model_.nq + this->model_.nv, " finite entries");
  x_ref_ = x_ref;
}

template <class S>
void StateCost<S>::residual(CostData<S>& d, robot::Data<S>&, const VectorX<S>& x, const VectorX<S>&) const {
  const int nq = this->model_.nq, nv = this->model_.nv;
  robot::differenceInto(this->model_, x_ref_.head(nq), x.head(nq), d.r.head(nv));
  d.r.tail(nv) = x.tail(nv) - x_ref_.tail(nv);
}

template <class S>
void StateCost<S>::residualDiff(CostData<S>&, robot::Data<S>&, const VectorX<S>&, const VectorX<S>&) const {
  // Rx = I (Euclidean joints; a manifold joint would put the Jacobian of difference here) and
  // Ru = 0, both written by createData().
}

// ---- control minus gravity ----

template <class S>
ControlGravityCost<S>::ControlGravityCost(const robot::Model<S>& model, VectorX<S> weights)
    : CostModel<S>(model, model.nv, std::move(weights),
                   {.q = true, .v = false, .u = true, .Ru_identity = true}) {
  require(this->nr() == model.nv, "ControlGravityCost: needs ", model.nv, " weights, got ", this->nr());
}

template <class S>
void ControlGravityCost<S>::residual(CostData<S>& d, robot::Data<S>& rd, const VectorX<S>&,
                                     const VectorX<S>& u) const {
  d.r = u - robot::computeGeneralizedGravity(this->model_, rd);  // at the placements of x's q
}

template <class S>
void ControlGravityCost<S>::residualDiff(CostData<S>& d, robot::Data<S>& rd, const VectorX<S>&,
                                         const VectorX<S>&) const {
  const int nv = this->model_.nv;
  // residual() left the subtree masses and first moments of these placements in rd.
  robot::computeGeneralizedGravityDerivativesFromGravity(this->model_, rd);
  d.Rx.leftCols(nv) = -rd.dg_dq;  // the v columns stay zero and Ru = I from createData()
}

// ---- sum ----

template <class S>
CostModel<S>& CostSum<S>::add(const std::string& name, std::unique_ptr<CostModel<S>> cost, S weight) {
  for (const auto& t : terms_) require(t.name != name, "CostSum: a term named '", name, "' already exists");
  require(cost != nullptr, "CostSum: term '", name, "' is null");
  terms_.push_back({name, std::move(cost), weight, true});
  return *terms_.back().cost;
}

template <class S>
typename CostSum<S>::Term& CostSum<S>::term(const std::string& name) {
  for (auto& t : terms_)
    if (t.name == name) return t;
  std::string known;
  for (const auto& t : terms_) known += (known.empty() ? "" : ", ") + t.name;
  throw InvalidArgument("CostSum: no term named '" + name + "' (terms: " + known + ")");
}

template <class S>
void CostSum<S>::setActive(const std::string& name, bool active) {
  term(name).active = active;
}

template <class S>
void CostSum<S>::setWeight(const std::string& name, S weight) {
  require(weight >= S(0), "CostSum: weight of '", name, "' must be >= 0, got ", weight);
  term(name).weight = weight;
}

template <class S>
typename CostSum<S>::Data CostSum<S>::createData() const {
  Data d;
  for (const auto& t : terms_) d.terms.push_back(t.cost->createData());
  d.Lx = VectorX<S>::Zero(ndx_);
  d.Lu = VectorX<S>::Zero(nu_);
  d.Lxx = MatrixX<S>::Zero(ndx_, ndx_);
  d.Lxu = MatrixX<S>::Zero(ndx_, nu_);
  d.Luu = MatrixX<S>::Zero(nu_, nu_);
  return d;
}

template <class S>
void CostSum<S>::calc(Data& d, robot::Data<S>& rd, const VectorX<S>& x, const VectorX<S>& u) const {
  d.cost = S(0);
  for (std::size_t i = 0; i < terms_.size(); ++i) {
    if (!terms_[i].active) continue;
    terms_[i].cost->calc(d.terms[i], rd, x, u);
    d.cost += terms_[i].weight * d.terms[i].cost;
  }
}

template <class S>
void CostSum<S>::calcDiff(Data& d, robot::Data<S>& rd, const VectorX<S>& x, const VectorX<S>& u) const {
  calcDiff(d, rd, x, u, d.Lx, d.Lu, d.Lxx, d.Lxu, d.Luu);
}

template <class S>
void CostSum<S>::calcDiff(Data& d, robot::Data<S>& rd, const VectorX<S>& x, const VectorX<S>& u,
                          VectorX<S>& Lx, VectorX<S>& Lu, MatrixX<S>& Lxx, MatrixX<S>& Lxu, MatrixX<S>& Luu,
                          S scale) const {
  require(Lx.size() == ndx_ && Lu.size() == nu_ && Lxx.rows() == ndx_ && Lxx.cols() == ndx_ &&
              Lxu.rows() == ndx_ && Lxu.cols() == nu_ && Luu.rows() == nu_ && Luu.cols() == nu_,
          "CostSum::calcDiff: outputs must be ", ndx_, ", ", nu_, ", ", ndx_, "x", ndx_, ", ", ndx_, "x", nu_,
          " and ", nu_, "x", nu_);
  Lx.setZero();
  Lu.setZero();
  Lxx.setZero();
  Lxu.setZero();
  Luu.setZero();
  for (std::size_t i = 0; i < terms_.size(); ++i) {
    if (!terms_[i].active) continue;
    terms_[i].cost->calcDiffAdd(d.terms[i], rd, x, u, scale * terms_[i].weight, Lx, Lu, Lxx, Lxu, Luu);
  }
}

}  // namespace poseservo::control
