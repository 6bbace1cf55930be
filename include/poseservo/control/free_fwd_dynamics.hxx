#pragma once
// Template bodies of free_fwd_dynamics.hpp.

#include "poseservo/core/error.hpp"
#include "poseservo/robot/configuration.hpp"
#include "poseservo/robot/derivatives.hpp"

namespace poseservo::control {

template <class S>
DifferentialActionData<S>::DifferentialActionData(const robot::Model<S>& model, const CostSum<S>& c)
    : robot(model),
      costs(c.createData()),
      a(VectorX<S>::Zero(model.nv)),
      Fx(MatrixX<S>::Zero(model.nv, 2 * model.nv)),
      Fu(MatrixX<S>::Zero(model.nv, model.nv)),
      Lx(VectorX<S>::Zero(2 * model.nv)),
      Lu(VectorX<S>::Zero(model.nv)),
      Lxx(MatrixX<S>::Zero(2 * model.nv, 2 * model.nv)),
      Lxu(MatrixX<S>::Zero(2 * model.nv, model.nv)),
      Luu(MatrixX<S>::Zero(model.nv, model.nv)),
      tau(VectorX<S>::Zero(model.nv)) {}

template <class S>
DifferentialActionModelFreeFwdDynamics<S>::DifferentialActionModelFreeFwdDynamics(
    std::shared_ptr<const robot::Model<S>> model, CostSum<S> costs)
    : model_(std::move(model)), costs_(std::move(costs)) {
  require(model_ != nullptr, "DifferentialActionModelFreeFwdDynamics: null robot model");
}

template <class S>
std::unique_ptr<DifferentialActionData<S>> DifferentialActionModelFreeFwdDynamics<S>::createData() const {
  return std::make_unique<DifferentialActionData<S>>(*model_, costs_);
}

template <class S>
void DifferentialActionModelFreeFwdDynamics<S>::calc(DifferentialActionData<S>& d, const VectorX<S>& x,
                                                     const VectorX<S>& u) const {
  const robot::Model<S>& m = *model_;
  const auto q = x.head(m.nq);
  const auto v = x.tail(m.nv);
  d.tau = u - m.damping.cwiseProduct(v);
  d.a = robot::aba(m, d.robot, q, v, d.tau);
  robot::forwardKinematics(m, d.robot, q);
  costs_.calc(d.costs, d.robot, x, u);
  d.cost = d.costs.cost;
}

template <class S>
void DifferentialActionModelFreeFwdDynamics<S>::calcDiff(DifferentialActionData<S>& d, const VectorX<S>& x,
                                                         const VectorX<S>& u) const {
  const robot::Model<S>& m = *model_;
  const int nv = m.nv;
  const auto q = x.head(m.nq);
  const auto v = x.tail(nv);
  d.tau = u - m.damping.cwiseProduct(v);
  robot::computeABADerivatives(m, d.robot, q, v, d.tau);
  d.Fx.leftCols(nv) = d.robot.ddq_dq;
  d.Fx.rightCols(nv) = d.robot.ddq_dv;
  d.Fx.rightCols(nv).noalias() -= d.robot.Minv * m.damping.asDiagonal();
  d.Fu = d.robot.Minv;
  robot::computeJointJacobians(m, d.robot, q);
  costs_.calcDiff(d.costs, d.robot, x, u);
  d.Lx = d.costs.Lx;
  d.Lu = d.costs.Lu;
  d.Lxx = d.costs.Lxx;
  d.Lxu = d.costs.Lxu;
  d.Luu = d.costs.Luu;
}

template <class S>
IntegratedActionModelEuler<S>::IntegratedActionModelEuler(
    std::unique_ptr<DifferentialActionModelFreeFwdDynamics<S>> differential, S dt)
    : ActionModel<S>(differential->nx(), differential->ndx(), differential->nu()),
      differential_(std::move(differential)),
      dt_(dt) {
  require(dt >= S(0), "IntegratedActionModelEuler: dt must be >= 0, got ", dt);
}

template <class S>
std::unique_ptr<ActionData<S>> IntegratedActionModelEuler<S>::createData() const {
  return std::make_unique<IntegratedActionData<S>>(this->nx(), this->ndx(), this->nu(), differential_->createData());
}

template <class S>
void IntegratedActionModelEuler<S>::calc(ActionData<S>& data, const VectorX<S>& x, const VectorX<S>& u) const {
  auto& d = static_cast<IntegratedActionData<S>&>(data);
  const robot::Model<S>& m = differential_->model();
  differential_->calc(*d.differential, x, u);
  if (dt_ == S(0)) {
    d.xnext = x;
    d.cost = d.differential->cost;
    return;
  }
  const VectorX<S> v_next = x.tail(m.nv) + dt_ * d.differential->a;
  d.xnext.head(m.nq) = robot::integrate(m, x.head(m.nq), VectorX<S>(dt_ * v_next));
  d.xnext.tail(m.nv) = v_next;
  d.cost = dt_ * d.differential->cost;
}

template <class S>
void IntegratedActionModelEuler<S>::calcDiff(ActionData<S>& data, const VectorX<S>& x, const VectorX<S>& u) const {
  auto& d = static_cast<IntegratedActionData<S>&>(data);
  const int nv = differential_->model().nv;
  DifferentialActionData<S>& dd = *d.differential;
  differential_->calcDiff(dd, x, u);
  if (dt_ == S(0)) {
    d.Fx.setIdentity();
    d.Fu.setZero();
    d.Lx = dd.Lx;
    d.Lu.setZero();
    d.Lxx = dd.Lxx;
    d.Lxu.setZero();
    d.Luu.setZero();
    return;
  }
  // v' = v + dt a, q' = q + dt v' (Euclidean joints: integrate's Jacobians are identities).
  const S dt2 = dt_ * dt_;
  d.Fx.topRows(nv) = dt2 * dd.Fx;
  d.Fx.topRows(nv).diagonal().array() += S(1);
  d.Fx.block(0, nv, nv, nv).diagonal().array() += dt_;
  d.Fx.bottomRows(nv) = dt_ * dd.Fx;
  d.Fx.block(nv, nv, nv, nv).diagonal().array() += S(1);
  d.Fu.topRows(nv) = dt2 * dd.Fu;
  d.Fu.bottomRows(nv) = dt_ * dd.Fu;
  d.Lx = dt_ * dd.Lx;
  d.Lu = dt_ * dd.Lu;
  d.Lxx = dt_ * dd.Lxx;
  d.Lxu = dt_ * dd.Lxu;
  d.Luu = dt_ * dd.Luu;
}

template <class S>
VectorX<S> IntegratedActionModelEuler<S>::difference(const VectorX<S>& x0, const VectorX<S>& x1) const {
  const robot::Model<S>& m = differential_->model();
  VectorX<S> dx(2 * m.nv);
  dx.head(m.nv) = robot::difference(m, x0.head(m.nq), x1.head(m.nq));
  dx.tail(m.nv) = x1.tail(m.nv) - x0.tail(m.nv);
  return dx;
}

template <class S>
VectorX<S> IntegratedActionModelEuler<S>::integrate(const VectorX<S>& x, const VectorX<S>& dx) const {
  const robot::Model<S>& m = differential_->model();
  VectorX<S> out(m.nq + m.nv);
  out.head(m.nq) = robot::integrate(m, x.head(m.nq), dx.head(m.nv));
  out.tail(m.nv) = x.tail(m.nv) + dx.tail(m.nv);
  return out;
}

}  // namespace poseservo::control
