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
  robot::updateGlobalPlacements(m, d.robot);  // ABA left the local placements of q
  costsAtPlacements(d, x, u);
}

template <class S>
void DifferentialActionModelFreeFwdDynamics<S>::costsAtPlacements(DifferentialActionData<S>& d,
                                                                  const VectorX<S>& x,
                                                                  const VectorX<S>& u) const {
  costs_.calc(d.costs, d.robot, x, u);
  d.cost = d.costs.cost;
}

template <class S>
void DifferentialActionModelFreeFwdDynamics<S>::calcDiff(DifferentialActionData<S>& d, const VectorX<S>& x,
                                                         const VectorX<S>& u,
                                                         const DifferentialOutputs<S>& out) const {
  const robot::Model<S>& m = *model_;
  const int nv = m.nv;
  const auto q = x.head(m.nq);
  const auto v = x.tail(nv);
  // calc() at this point already ran ABA: reuse its accelerations.
  robot::computeABADerivativesAt(m, d.robot, q, v, d.a);
  derivativesFromAba(d, x, u, out);
}

template <class S>
void DifferentialActionModelFreeFwdDynamics<S>::derivativesFromAba(DifferentialActionData<S>& d,
                                                                   const VectorX<S>& x, const VectorX<S>& u,
                                                                   const DifferentialOutputs<S>& out) const {
  const robot::Model<S>& m = *model_;
  const int nv = m.nv;
  out.Fx.resize(nv, 2 * nv);
  out.Fx.leftCols(nv) = d.robot.ddq_dq;
  out.Fx.rightCols(nv) = d.robot.ddq_dv;
  out.Fx.rightCols(nv).noalias() -= d.robot.Minv * m.damping.asDiagonal();
  out.Fu = d.robot.Minv;
  robot::jointJacobiansFromDerivatives(m, d.robot);  // the derivatives left the world axes of q
  costDerivatives(d, x, u, out);
}

template <class S>
void DifferentialActionModelFreeFwdDynamics<S>::calcWithDiff(DifferentialActionData<S>& d,
                                                             const VectorX<S>& x, const VectorX<S>& u,
                                                             const DifferentialOutputs<S>& out) const {
  const robot::Model<S>& m = *model_;
  const auto q = x.head(m.nq);
  const auto v = x.tail(m.nv);
  d.tau = u - m.damping.cwiseProduct(v);
  robot::computeABADerivatives(m, d.robot, q, v, d.tau);  // also the world placements of q
  d.a = d.robot.ddq;
  costsAtPlacements(d, x, u);
  derivativesFromAba(d, x, u, out);
}

template <class S>
void DifferentialActionModelFreeFwdDynamics<S>::costDerivatives(DifferentialActionData<S>& d,
                                                                const VectorX<S>& x, const VectorX<S>& u,
                                                                const DifferentialOutputs<S>& out) const {
  costs_.calcDiff(d.costs, d.robot, x, u, out.Lx, out.Lu, out.Lxx, out.Lxu, out.Luu, out.cost_scale);
}

template <class S>
void DifferentialActionModelFreeFwdDynamics<S>::calcCost(DifferentialActionData<S>& d, const VectorX<S>& x,
                                                         const VectorX<S>& u) const {
  robot::forwardKinematics(*model_, d.robot, x.head(model_->nq));
  costs_.calc(d.costs, d.robot, x, u);
  d.cost = d.costs.cost;
}

template <class S>
void DifferentialActionModelFreeFwdDynamics<S>::calcCostDiff(DifferentialActionData<S>& d,
                                                             const VectorX<S>& x, const VectorX<S>& u) const {
  robot::computeJointJacobians(*model_, d.robot, x.head(model_->nq));
  costDerivatives(d, x, u, ownOutputs(d));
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
  return std::make_unique<IntegratedActionData<S>>(this->nx(), this->ndx(), this->nu(),
                                                   differential_->createData());
}

template <class S>
void IntegratedActionModelEuler<S>::calc(ActionData<S>& data, const VectorX<S>& x,
                                         const VectorX<S>& u) const {
  auto& d = static_cast<IntegratedActionData<S>&>(data);
  if (dt_ == S(0)) {  // a terminal knot: the state does not move, no dynamics needed
    differential_->calcCost(*d.differential, x, u);
    d.xnext = x;
    d.cost = d.differential->cost;
    return;
  }
  differential_->calc(*d.differential, x, u);
  integrateStep(d, x);
}

template <class S>
void IntegratedActionModelEuler<S>::integrateStep(IntegratedActionData<S>& d, const VectorX<S>& x) const {
  const robot::Model<S>& m = differential_->model();
  // In place (no temporaries): v_next, then q (+) dt v_next.
  d.xnext.tail(m.nv) = x.tail(m.nv) + dt_ * d.differential->a;
  d.dq = dt_ * d.xnext.tail(m.nv);
  robot::integrateInto(m, x.head(m.nq), d.dq, d.xnext.head(m.nq));
  d.cost = dt_ * d.differential->cost;
}

template <class S>
void IntegratedActionModelEuler<S>::calcDiff(ActionData<S>& data, const VectorX<S>& x,
                                             const VectorX<S>& u) const {
  auto& d = static_cast<IntegratedActionData<S>&>(data);
  DifferentialActionData<S>& dd = *d.differential;
  if (dt_ == S(0)) {
    differential_->calcCostDiff(dd, x, u);
    d.euler_dt = S(-1);
    d.dense_jacobians = true;
    d.Fx.setIdentity();
    d.Fu.setZero();
    d.Lx = dd.Lx;
    d.Lu.setZero();
    d.Lxx = dd.Lxx;
    d.Lxu.setZero();
    d.Luu.setZero();
    return;
  }
  differential_->calcDiff(dd, x, u, knotOutputs(d));
  chainDerivatives(d);
}

template <class S>
void IntegratedActionModelEuler<S>::calcWithDiff(ActionData<S>& data, const VectorX<S>& x,
                                                 const VectorX<S>& u) const {
  if (dt_ == S(0)) {  // a terminal knot has no dynamics to share
    ActionModel<S>::calcWithDiff(data, x, u);
    return;
  }
  auto& d = static_cast<IntegratedActionData<S>&>(data);
  differential_->calcWithDiff(*d.differential, x, u, knotOutputs(d));
  integrateStep(d, x);
  chainDerivatives(d);
}

template <class S>
DifferentialOutputs<S> IntegratedActionModelEuler<S>::knotOutputs(IntegratedActionData<S>& d) const {
  // l_knot = dt l(x, u): the differential's cost derivatives times dt, written in place.
  return {d.Ax, d.Au, d.Lx, d.Lu, d.Lxx, d.Lxu, d.Luu, dt_};
}

template <class S>
void IntegratedActionModelEuler<S>::chainDerivatives(IntegratedActionData<S>& d) const {
  // v' = v + dt a, q' = q + dt v' (Euclidean joints: integrate's Jacobians are identities):
  // Fx = [I, dt I; 0, I] + [dt^2 I; dt I] Ax, Fu = [dt^2 I; dt I] Au, written by denseJacobians
  // when someone asks. Ax, Au and the cost derivatives are already in d (knotOutputs).
  d.euler_dt = dt_;
  d.dense_jacobians = false;
}

template <class S>
void IntegratedActionModelEuler<S>::difference(const VectorX<S>& x0, const VectorX<S>& x1,
                                               VectorX<S>& dx) const {
  const robot::Model<S>& m = differential_->model();
  dx.resize(2 * m.nv);
  robot::differenceInto(m, x0.head(m.nq), x1.head(m.nq), dx.head(m.nv));
  dx.tail(m.nv) = x1.tail(m.nv) - x0.tail(m.nv);
}

template <class S>
void IntegratedActionModelEuler<S>::integrate(const VectorX<S>& x, const VectorX<S>& dx,
                                              VectorX<S>& out) const {
  const robot::Model<S>& m = differential_->model();
  out.resize(m.nq + m.nv);
  robot::integrateInto(m, x.head(m.nq), dx.head(m.nv), out.head(m.nq));
  out.tail(m.nv) = x.tail(m.nv) + dx.tail(m.nv);
}

template <class S>
IntegratedActionModelRK4<S>::IntegratedActionModelRK4(
    std::unique_ptr<DifferentialActionModelFreeFwdDynamics<S>> differential, S dt)
    : ActionModel<S>(differential->nx(), differential->ndx(), differential->nu()),
      differential_(std::move(differential)),
      dt_(dt) {
  require(dt > S(0), "IntegratedActionModelRK4: dt must be > 0 (use Euler with dt = 0 as terminal), got ",
          dt);
  require(differential_->model().nq == differential_->model().nv,
          "IntegratedActionModelRK4: needs Euclidean joints (nq == nv)");
}

template <class S>
std::unique_ptr<ActionData<S>> IntegratedActionModelRK4<S>::createData() const {
  auto d = std::make_unique<RK4ActionData<S>>(this->nx(), this->ndx(), this->nu());
  for (auto& stage : d->stages) stage = differential_->createData();
  return d;
}

template <class S>
void IntegratedActionModelRK4<S>::calc(ActionData<S>& data, const VectorX<S>& x, const VectorX<S>& u) const {
  auto& d = static_cast<RK4ActionData<S>&>(data);
  const int nv = differential_->model().nv;
  const S c[4] = {S(0), S(0.5) * dt_, S(0.5) * dt_, dt_};  // stage offsets
  const S w[4] = {S(1), S(2), S(2), S(1)};
  VectorX<S> k = VectorX<S>::Zero(2 * nv), sum = VectorX<S>::Zero(2 * nv), xi = x;
  for (int s = 0; s < 4; ++s) {
    xi = x + c[s] * k;
    differential_->calc(*d.stages[s], xi, u);
    k.head(nv) = xi.tail(nv);
    k.tail(nv) = d.stages[s]->a;
    sum += w[s] * k;
  }
  d.xnext = x + (dt_ / S(6)) * sum;
  d.cost = dt_ * d.stages[0]->cost;
}

template <class S>
void IntegratedActionModelRK4<S>::calcDiff(ActionData<S>& data, const VectorX<S>& x,
                                           const VectorX<S>& u) const {
  auto& d = static_cast<RK4ActionData<S>&>(data);
  const int nv = differential_->model().nv, ndx = 2 * nv, nu = this->nu();
  const S c[4] = {S(0), S(0.5) * dt_, S(0.5) * dt_, dt_};
  const S w[4] = {S(1), S(2), S(2), S(1)};
  VectorX<S> k = VectorX<S>::Zero(ndx), xi = x;
  MatrixX<S> dk_dx = MatrixX<S>::Zero(ndx, ndx), dk_du = MatrixX<S>::Zero(ndx, nu);
  MatrixX<S> sum_x = MatrixX<S>::Zero(ndx, ndx), sum_u = MatrixX<S>::Zero(ndx, nu);
  for (int s = 0; s < 4; ++s) {
    // Stage state x_s = x + c_s k_{s-1}, so d x_s = (I + c_s dk_{s-1}) dx + c_s dk_{s-1} du.
    xi = x + c[s] * k;
    DifferentialActionData<S>& st = *d.stages[s];
    differential_->calc(st, xi, u);
    differential_->calcDiff(st, xi, u);
    MatrixX<S> dxs_dx = c[s] * dk_dx;
    dxs_dx.diagonal().array() += S(1);
    const MatrixX<S> dxs_du = c[s] * dk_du;
    // k_s = (v_s, a_s): its rows follow from d v_s = [0 I] d x_s and d a_s = Fx d x_s + Fu du.
    MatrixX<S> next_dx(ndx, ndx), next_du(ndx, nu);
    next_dx.topRows(nv) = dxs_dx.bottomRows(nv);
    next_du.topRows(nv) = dxs_du.bottomRows(nv);
    next_dx.bottomRows(nv).noalias() = st.Fx * dxs_dx;
    next_du.bottomRows(nv).noalias() = st.Fx * dxs_du + st.Fu;
    dk_dx = next_dx;
    dk_du = next_du;
    k.head(nv) = xi.tail(nv);
    k.tail(nv) = st.a;
    sum_x += w[s] * dk_dx;
    sum_u += w[s] * dk_du;
  }
  d.Fx = (dt_ / S(6)) * sum_x;
  d.Fx.diagonal().array() += S(1);
  d.Fu = (dt_ / S(6)) * sum_u;
  const DifferentialActionData<S>& first = *d.stages[0];
  d.Lx = dt_ * first.Lx;
  d.Lu = dt_ * first.Lu;
  d.Lxx = dt_ * first.Lxx;
  d.Lxu = dt_ * first.Lxu;
  d.Luu = dt_ * first.Luu;
}

}  // namespace poseservo::control
