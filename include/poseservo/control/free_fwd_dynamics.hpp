#pragma once
/// Torque-controlled robot dynamics as action models:
/// - DifferentialActionModelFreeFwdDynamics: continuous time, a = ABA(q, v, u - damping v)
///   (armature in the model's mass matrix), with a running cost.
/// - IntegratedActionModelEuler: semi-implicit Euler, v' = v + dt a, q' = q (+) dt v', cost dt l;
///   with dt = 0 it is a terminal model (x' = x, cost l, u ignored).
/// - IntegratedActionModelRK4: classical Runge-Kutta 4 on x = (q, v) with u held over the step,
///   cost dt l(x, u) at the start of the step; derivatives by the chain rule through the stages.

#include <memory>

#include "poseservo/control/action.hpp"
#include "poseservo/control/costs.hpp"
#include "poseservo/robot/model.hpp"

namespace poseservo::control {

template <class S>
struct DifferentialActionData {
  DifferentialActionData(const robot::Model<S>& model, const CostSum<S>& costs);
  robot::Data<S> robot;
  typename CostSum<S>::Data costs;
  VectorX<S> a;       ///< joint accelerations
  MatrixX<S> Fx, Fu;  ///< da/dx (nv x 2nv), da/du (nv x nu)
  S cost = S(0);
  VectorX<S> Lx, Lu;
  MatrixX<S> Lxx, Lxu, Luu;
  VectorX<S> tau;  ///< u - damping v
};

/// Where calcDiff writes the derivatives: the differential data's own Fx ... Luu (ownOutputs),
/// or straight into an integrator's knot data, the cost derivatives scaled by cost_scale (the
/// Euler integrator's dt), which saves copying and scaling them there.
template <class S>
struct DifferentialOutputs {
  MatrixX<S>& Fx;  ///< da/dx, nv x 2nv (resized if needed)
  MatrixX<S>& Fu;  ///< da/du, nv x nu
  VectorX<S>& Lx;
  VectorX<S>& Lu;
  MatrixX<S>& Lxx;
  MatrixX<S>& Lxu;
  MatrixX<S>& Luu;
  S cost_scale = S(1);
};
template <class S>
DifferentialOutputs<S> ownOutputs(DifferentialActionData<S>& d) {
  return {d.Fx, d.Fu, d.Lx, d.Lu, d.Lxx, d.Lxu, d.Luu, S(1)};
}

template <class S>
class DifferentialActionModelFreeFwdDynamics {
 public:
  /// The robot model is shared by every knot (and thread) of a problem.
  DifferentialActionModelFreeFwdDynamics(std::shared_ptr<const robot::Model<S>> model, CostSum<S> costs);

  std::unique_ptr<DifferentialActionData<S>> createData() const;
  void calc(DifferentialActionData<S>& data, const VectorX<S>& x, const VectorX<S>& u) const;
  /// Derivatives at (x, u) into data.Fx ... data.Luu; calc() must have been called at the same
  /// point.
  void calcDiff(DifferentialActionData<S>& data, const VectorX<S>& x, const VectorX<S>& u) const {
    calcDiff(data, x, u, ownOutputs(data));
  }
  /// The same into `out` (data.Fx ... data.Luu are then not written).
  void calcDiff(DifferentialActionData<S>& data, const VectorX<S>& x, const VectorX<S>& u,
                const DifferentialOutputs<S>& out) const;
  /// calc and calcDiff at once: the accelerations come out of the derivative passes
  /// (computeABADerivatives) instead of a separate ABA; equal to calc + calcDiff to rounding.
  void calcWithDiff(DifferentialActionData<S>& data, const VectorX<S>& x, const VectorX<S>& u) const {
    calcWithDiff(data, x, u, ownOutputs(data));
  }
  void calcWithDiff(DifferentialActionData<S>& data, const VectorX<S>& x, const VectorX<S>& u,
                    const DifferentialOutputs<S>& out) const;
  /// The cost alone, without the dynamics (data.a, Fx, Fu are left as they are): for terminal
  /// knots, whose integrator does not move. calcCostDiff after calcCost at the same point.
  void calcCost(DifferentialActionData<S>& data, const VectorX<S>& x, const VectorX<S>& u) const;
  void calcCostDiff(DifferentialActionData<S>& data, const VectorX<S>& x, const VectorX<S>& u) const;

  const robot::Model<S>& model() const { return *model_; }
  std::shared_ptr<const robot::Model<S>> modelPtr() const { return model_; }
  CostSum<S>& costs() { return costs_; }
  const CostSum<S>& costs() const { return costs_; }
  int nx() const { return model_->nq + model_->nv; }
  int ndx() const { return 2 * model_->nv; }
  int nu() const { return model_->nv; }

 private:
  /// The costs at the world placements already in data.robot: data.costs and data.cost.
  void costsAtPlacements(DifferentialActionData<S>& data, const VectorX<S>& x, const VectorX<S>& u) const;
  /// Fx, Fu and the costs' derivatives into `out` from the ABA derivatives in data.robot (whose
  /// world placements they left).
  void derivativesFromAba(DifferentialActionData<S>& data, const VectorX<S>& x, const VectorX<S>& u,
                          const DifferentialOutputs<S>& out) const;
  /// Costs' derivatives into out.L.. (the robot data prepared for them).
  void costDerivatives(DifferentialActionData<S>& data, const VectorX<S>& x, const VectorX<S>& u,
                       const DifferentialOutputs<S>& out) const;

  std::shared_ptr<const robot::Model<S>> model_;
  CostSum<S> costs_;
};

template <class S>
struct IntegratedActionData : ActionData<S> {
  IntegratedActionData(int nx, int ndx, int nu, std::unique_ptr<DifferentialActionData<S>> d)
      : ActionData<S>(nx, ndx, nu), differential(std::move(d)), dq(VectorX<S>::Zero(ndx / 2)) {
    this->Ax.setZero(ndx / 2, ndx);
    this->Au.setZero(ndx / 2, nu);
  }
  std::unique_ptr<DifferentialActionData<S>> differential;
  VectorX<S> dq;  ///< dt * v_next, calc's workspace
};

template <class S>
class IntegratedActionModelEuler final : public ActionModel<S> {
 public:
  /// dt = 0 makes a terminal model.
  IntegratedActionModelEuler(std::unique_ptr<DifferentialActionModelFreeFwdDynamics<S>> differential, S dt);

  std::unique_ptr<ActionData<S>> createData() const override;
  void calc(ActionData<S>& data, const VectorX<S>& x, const VectorX<S>& u) const override;
  void calcDiff(ActionData<S>& data, const VectorX<S>& x, const VectorX<S>& u) const override;
  void calcWithDiff(ActionData<S>& data, const VectorX<S>& x, const VectorX<S>& u) const override;
  void difference(const VectorX<S>& x0, const VectorX<S>& x1, VectorX<S>& dx) const override;
  void integrate(const VectorX<S>& x, const VectorX<S>& dx, VectorX<S>& out) const override;
  using ActionModel<S>::difference;
  using ActionModel<S>::integrate;

  DifferentialActionModelFreeFwdDynamics<S>& differential() { return *differential_; }
  const DifferentialActionModelFreeFwdDynamics<S>& differential() const { return *differential_; }
  S dt() const { return dt_; }

 private:
  /// The Euler step after the differential calc: xnext and the cost.
  void integrateStep(IntegratedActionData<S>& data, const VectorX<S>& x) const;
  /// Where the differential writes its derivatives for this knot: Ax, Au and the knot's cost
  /// derivatives, scaled by dt (the Euler chain rule of the cost).
  DifferentialOutputs<S> knotOutputs(IntegratedActionData<S>& data) const;
  /// The rest of the Euler chain rule after the differential calcDiff: the structure flags.
  void chainDerivatives(IntegratedActionData<S>& data) const;

  std::unique_ptr<DifferentialActionModelFreeFwdDynamics<S>> differential_;
  S dt_;
};

/// Data of the RK4 model: one differential data per stage.
template <class S>
struct RK4ActionData : ActionData<S> {
  RK4ActionData(int nx, int ndx, int nu) : ActionData<S>(nx, ndx, nu) {}
  std::unique_ptr<DifferentialActionData<S>> stages[4];
};

template <class S>
class IntegratedActionModelRK4 final : public ActionModel<S> {
 public:
  IntegratedActionModelRK4(std::unique_ptr<DifferentialActionModelFreeFwdDynamics<S>> differential, S dt);

  std::unique_ptr<ActionData<S>> createData() const override;
  void calc(ActionData<S>& data, const VectorX<S>& x, const VectorX<S>& u) const override;
  void calcDiff(ActionData<S>& data, const VectorX<S>& x, const VectorX<S>& u) const override;

  DifferentialActionModelFreeFwdDynamics<S>& differential() { return *differential_; }
  S dt() const { return dt_; }

 private:
  std::unique_ptr<DifferentialActionModelFreeFwdDynamics<S>> differential_;
  S dt_;
};

extern template struct DifferentialActionData<double>;
extern template class DifferentialActionModelFreeFwdDynamics<double>;
extern template class IntegratedActionModelEuler<double>;
extern template class IntegratedActionModelRK4<double>;

}  // namespace poseservo::control

#include "poseservo/control/free_fwd_dynamics.hxx"
