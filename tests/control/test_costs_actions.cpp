#include <gtest/gtest.h>

#include "poseservo/control/free_fwd_dynamics.hpp"
#include "poseservo/robot/configuration.hpp"
#include "support/control_fixtures.hpp"

namespace poseservo::control {
namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;

class PandaCosts : public ::testing::Test {
 protected:
  std::shared_ptr<robot::Modeld> model = [] {
    auto m = std::make_shared<robot::Modeld>(test::pandaModel());
    m->armature = VectorXd::Constant(7, 0.1);
    return m;
  }();
  robot::Datad data{*model};
  int camera = model->frameId("camera_optical_frame");
  VectorXd randomState() {
    VectorXd x(14);
    x << robot::randomConfiguration(*model, test::robotRng()), test::randomVector(7);
    return x;
  }
  SE3d randomTarget() {
    return SE3d(SO3d::exp(test::randomVector(3, 0.5)),
                Eigen::Vector3d(0.4, 0.1, 0.5) + test::randomVector(3, 0.1));
  }
  // Residual and its Jacobians at (x, u), with the robot data prepared as an action model does.
  void evaluate(const CostModel<double>& cost, CostData<double>& d, const VectorXd& x, const VectorXd& u,
                bool diff) {
    robot::forwardKinematics(*model, data, x.head(7));
    cost.calc(d, data, x, u);
    if (diff) {
      robot::computeJointJacobians(*model, data, x.head(7));
      cost.calcDiff(d, data, x, u);
    }
  }
  void checkCost(const CostModel<double>& cost) {
    CostData<double> d = cost.createData();
    for (int trial = 0; trial < 5; ++trial) {
      const VectorXd x = randomState(), u = test::randomVector(7, 3.0);
      evaluate(cost, d, x, u, true);
      const CostData<double> at = d;
      auto residual_x = [&](const VectorXd& xx) {
        evaluate(cost, d, xx, u, false);
        return VectorXd(d.r);
      };
      auto residual_u = [&](const VectorXd& uu) {
        evaluate(cost, d, x, uu, false);
        return VectorXd(d.r);
      };
      auto cost_x = [&](const VectorXd& xx) {
        evaluate(cost, d, xx, u, false);
        return VectorXd::Constant(1, d.cost);
      };
      const MatrixXd Rx = test::tangentDifference(residual_x, test::plus, x, 14);
      const MatrixXd Ru = test::tangentDifference(residual_u, test::plus, u, 7);
      const MatrixXd Lx = test::tangentDifference(cost_x, test::plus, x, 14);
      EXPECT_LT((at.Rx - Rx).norm(), 1e-6 * (1 + Rx.norm())) << at.Rx << "\n\n" << Rx;
      EXPECT_LT((at.Ru - Ru).norm(), 1e-6 * (1 + Ru.norm()));
      EXPECT_LT((at.Lx - Lx.transpose()).norm(), 1e-6 * (1 + Lx.norm()));
      EXPECT_TRUE(at.Lxx.isApprox(at.Lxx.transpose()));
      // The structured Gauss-Newton products equal the dense ones.
      const MatrixXd W = cost.weights().asDiagonal();
      const auto expectSame = [](const MatrixXd& got, const MatrixXd& want, const char* what) {
        EXPECT_LT((got - want).norm(), 1e-12 * (1 + want.norm())) << what << "\n" << got << "\n\n" << want;
      };
      expectSame(at.Lx, at.Rx.transpose() * W * at.r, "Lx");
      expectSame(at.Lu, at.Ru.transpose() * W * at.r, "Lu");
      expectSame(at.Lxx, at.Rx.transpose() * W * at.Rx, "Lxx");
      expectSame(at.Lxu, at.Rx.transpose() * W * at.Ru, "Lxu");
      expectSame(at.Luu, at.Ru.transpose() * W * at.Ru, "Luu");
    }
  }
};

TEST_F(PandaCosts, FramePlacementResidualJacobianMatchesFiniteDifferences) {
  FramePlacementCost<double> cost(*model, 7, camera, randomTarget(), VectorXd::LinSpaced(6, 1.0, 3.0));
  checkCost(cost);
}

TEST_F(PandaCosts, FramePlacementResidualIsZeroAtTheTarget) {
  const VectorXd x = randomState();
  robot::forwardKinematics(*model, data, x.head(7));
  const SE3d at = robot::updateFramePlacement(*model, data, camera);
  FramePlacementCost<double> cost(*model, 7, camera, at, VectorXd::Ones(6));
  CostData<double> d = cost.createData();
  evaluate(cost, d, x, VectorXd::Zero(7), false);
  EXPECT_LT(d.r.norm(), 1e-12);
  EXPECT_LT(d.cost, 1e-24);
  // 10 cm along the target's x axis: the residual's linear part is -0.1 x (the frame is behind).
  cost.setReference(at * SE3d::fromTranslation(Eigen::Vector3d(0.1, 0, 0)));
  evaluate(cost, d, x, VectorXd::Zero(7), false);
  EXPECT_TRUE(d.r.head<3>().isApprox(Eigen::Vector3d(-0.1, 0, 0), 1e-12));
  EXPECT_NEAR(d.cost, 0.5 * 0.01, 1e-14);
}

TEST_F(PandaCosts, FrameVelocityResidualJacobianMatchesFiniteDifferences) {
  robot::Vector6<double> v_ref;
  v_ref << 0.1, -0.2, 0.05, 0.3, 0.0, -0.1;
  FrameVelocityCost<double> cost(*model, 7, camera, v_ref, VectorXd::LinSpaced(6, 1.0, 2.0));
  checkCost(cost);
}

TEST_F(PandaCosts, StateResidualJacobianMatchesFiniteDifferences) {
  StateCost<double> cost(*model, 7, randomState(), VectorXd::LinSpaced(14, 0.3, 3.0));
  checkCost(cost);
}

TEST_F(PandaCosts, ControlGravityResidualJacobianMatchesFiniteDifferences) {
  ControlGravityCost<double> cost(*model, VectorXd::Constant(7, 0.1));
  checkCost(cost);
}

TEST_F(PandaCosts, CostSumAddsSwitchableWeightedTerms) {
  CostSum<double> sum(14, 7);
  sum.add("gravity", std::make_unique<ControlGravityCost<double>>(*model, VectorXd::Ones(7)), 2.0);
  sum.add("state", std::make_unique<StateCost<double>>(*model, 7, VectorXd::Zero(14), VectorXd::Ones(14)));
  EXPECT_THROW(sum.add("state", std::make_unique<StateCost<double>>(*model, 7, VectorXd::Zero(14),
                                                                    VectorXd::Ones(14))),
               InvalidArgument);
  auto d = sum.createData();
  const VectorXd x = randomState(), u = test::randomVector(7);
  robot::forwardKinematics(*model, data, x.head(7));
  sum.calc(d, data, x, u);
  const double both = d.cost;
  const double state_only = 0.5 * x.squaredNorm();
  sum.setActive("gravity", false);
  sum.calc(d, data, x, u);
  EXPECT_NEAR(d.cost, state_only, 1e-12);
  sum.setActive("gravity", true);
  sum.setWeight("gravity", 1.0);
  sum.calc(d, data, x, u);
  EXPECT_NEAR(both - state_only, 2 * (d.cost - state_only), 1e-9);
  // The sum's derivatives are the weighted sum of the terms' own.
  sum.add("placement",
          std::make_unique<FramePlacementCost<double>>(*model, 7, camera, randomTarget(),
                                                       VectorXd::LinSpaced(6, 1.0, 4.0)),
          3.0);
  d = sum.createData();
  sum.calc(d, data, x, u);
  robot::computeJointJacobians(*model, data, x.head(7));
  sum.calcDiff(d, data, x, u);
  MatrixXd Lxx = MatrixXd::Zero(14, 14), Lxu = MatrixXd::Zero(14, 7), Luu = MatrixXd::Zero(7, 7);
  VectorXd Lx = VectorXd::Zero(14), Lu = VectorXd::Zero(7);
  for (const auto& term : sum.terms()) {
    CostData<double> t = term.cost->createData();
    term.cost->calc(t, data, x, u);
    term.cost->calcDiff(t, data, x, u);
    Lx += term.weight * t.Lx;
    Lu += term.weight * t.Lu;
    Lxx += term.weight * t.Lxx;
    Lxu += term.weight * t.Lxu;
    Luu += term.weight * t.Luu;
  }
  EXPECT_LT((d.Lx - Lx).norm(), 1e-12 * (1 + Lx.norm()));
  EXPECT_LT((d.Lu - Lu).norm(), 1e-12 * (1 + Lu.norm()));
  EXPECT_LT((d.Lxx - Lxx).norm(), 1e-12 * (1 + Lxx.norm()));
  EXPECT_LT((d.Lxu - Lxu).norm(), 1e-12 * (1 + Lxu.norm()));
  EXPECT_LT((d.Luu - Luu).norm(), 1e-12 * (1 + Luu.norm()));
  EXPECT_THROW(sum.setActive("nope", true), InvalidArgument);
  EXPECT_THROW(FramePlacementCost<double>(*model, 7, camera, SE3d(), VectorXd::Ones(5)), InvalidArgument);
  EXPECT_THROW(ControlGravityCost<double>(*model, VectorXd::Constant(7, -1.0)), InvalidArgument);
}

class PandaActions : public PandaCosts {
 protected:
  std::unique_ptr<DifferentialActionModelFreeFwdDynamics<double>> makeDifferential() {
    CostSum<double> costs(14, 7);
    costs.add("placement", std::make_unique<FramePlacementCost<double>>(*model, 7, camera, randomTarget(),
                                                                        VectorXd::Constant(6, 20.0)));
    costs.add("state",
              std::make_unique<StateCost<double>>(*model, 7, randomState(), VectorXd::Constant(14, 0.3)));
    costs.add("control", std::make_unique<ControlGravityCost<double>>(*model, VectorXd::Constant(7, 0.1)));
    return std::make_unique<DifferentialActionModelFreeFwdDynamics<double>>(model, std::move(costs));
  }
};

TEST_F(PandaActions, DifferentialModelDerivativesMatchFiniteDifferences) {
  auto dam = makeDifferential();
  auto d = dam->createData();
  for (int trial = 0; trial < 3; ++trial) {
    const VectorXd x = randomState(), u = test::randomVector(7, 5.0);
    dam->calc(*d, x, u);
    dam->calcDiff(*d, x, u);
    const MatrixXd Fx = d->Fx, Fu = d->Fu;
    const VectorXd Lx = d->Lx, Lu = d->Lu;
    auto fd = dam->createData();
    auto acc_x = [&](const VectorXd& xx) {
      dam->calc(*fd, xx, u);
      return VectorXd(fd->a);
    };
    auto acc_u = [&](const VectorXd& uu) {
      dam->calc(*fd, x, uu);
      return VectorXd(fd->a);
    };
    auto cost_x = [&](const VectorXd& xx) {
      dam->calc(*fd, xx, u);
      return VectorXd::Constant(1, fd->cost);
    };
    auto cost_u = [&](const VectorXd& uu) {
      dam->calc(*fd, x, uu);
      return VectorXd::Constant(1, fd->cost);
    };
    const MatrixXd Fx_fd = test::tangentDifference(acc_x, test::plus, x, 14);
    const MatrixXd Fu_fd = test::tangentDifference(acc_u, test::plus, u, 7);
    EXPECT_LT((Fx - Fx_fd).norm(), 1e-6 * (1 + Fx.norm()));
    EXPECT_LT((Fu - Fu_fd).norm(), 1e-6 * (1 + Fu.norm()));
    EXPECT_LT((Lx - test::tangentDifference(cost_x, test::plus, x, 14).transpose()).norm(),
              1e-5 * (1 + Lx.norm()));
    EXPECT_LT((Lu - test::tangentDifference(cost_u, test::plus, u, 7).transpose()).norm(),
              1e-5 * (1 + Lu.norm()));
  }
}

/// Fx, Fu and Lx of a discrete action model against central differences in its tangent space.
void expectDiscreteDerivativesMatch(const ActionModel<double>& model, const VectorXd& x, const VectorXd& u) {
  auto d = model.createData();
  auto fd = model.createData();
  model.calc(*d, x, u);
  model.calcDiff(*d, x, u);
  denseJacobians(*d);  // the Euler integrator leaves Fx and Fu to its structure until asked
  auto next_x = [&](const VectorXd& xx) {
    model.calc(*fd, xx, u);
    return model.difference(d->xnext, fd->xnext);
  };
  auto next_u = [&](const VectorXd& uu) {
    model.calc(*fd, x, uu);
    return model.difference(d->xnext, fd->xnext);
  };
  auto cost_x = [&](const VectorXd& xx) {
    model.calc(*fd, xx, u);
    return VectorXd::Constant(1, fd->cost);
  };
  auto integrate = [&](const VectorXd& xx, const VectorXd& dx) { return model.integrate(xx, dx); };
  const MatrixXd Fx_fd = test::tangentDifference(next_x, integrate, x, model.ndx());
  const MatrixXd Fu_fd = test::tangentDifference(next_u, test::plus, u, model.nu());
  EXPECT_LT((d->Fx - Fx_fd).norm(), 1e-6 * (1 + Fx_fd.norm()));
  EXPECT_LT((d->Fu - Fu_fd).norm(), 1e-7 * (1 + Fu_fd.norm()));
  EXPECT_LT((d->Lx - test::tangentDifference(cost_x, integrate, x, model.ndx()).transpose()).norm(),
            1e-6 * (1 + d->Lx.norm()));
}

TEST_F(PandaActions, EulerModelDerivativesMatchFiniteDifferences) {
  const IntegratedActionModelEuler<double> euler(makeDifferential(), 0.01);
  const VectorXd x = randomState(), u = test::randomVector(7, 5.0);
  expectDiscreteDerivativesMatch(euler, x, u);
  // Semi-implicit Euler by hand: v' = v + dt a, q' = q + dt v'.
  auto d = euler.createData();
  euler.calc(*d, x, u);
  auto dd = makeDifferential();
  auto ddata = dd->createData();
  dd->calc(*ddata, x, u);
  const VectorXd v_next = x.tail(7) + 0.01 * ddata->a;
  EXPECT_TRUE(d->xnext.tail(7).isApprox(v_next, 1e-12));
  EXPECT_TRUE(d->xnext.head(7).isApprox(x.head(7) + 0.01 * v_next, 1e-12));
}

TEST_F(PandaActions, EulerKnotHoldsTheDifferentialDerivativesTimesDt) {
  // The differential model writes straight into the knot (Ax, Au, and the cost derivatives
  // scaled by dt); against its own outputs, written into its own data.
  const double dt = 0.01;
  const IntegratedActionModelEuler<double> euler(makeDifferential(), dt);
  const auto& differential = euler.differential();
  auto d = euler.createData();
  auto own = differential.createData();
  for (int trial = 0; trial < 3; ++trial) {
    const VectorXd x = randomState(), u = test::randomVector(7, 5.0);
    euler.calc(*d, x, u);
    euler.calcDiff(*d, x, u);
    differential.calc(*own, x, u);
    differential.calcDiff(*own, x, u);
    const auto near = [](const auto& a, const auto& b) { return (a - b).norm() <= 1e-13 * (1 + b.norm()); };
    EXPECT_TRUE(near(d->Ax, own->Fx));
    EXPECT_TRUE(near(d->Au, own->Fu));
    EXPECT_TRUE(near(d->Lx, VectorXd(dt * own->Lx)));
    EXPECT_TRUE(near(d->Lu, VectorXd(dt * own->Lu)));
    EXPECT_TRUE(near(d->Lxx, MatrixXd(dt * own->Lxx)));
    EXPECT_TRUE(near(d->Lxu, MatrixXd(dt * own->Lxu)));
    EXPECT_TRUE(near(d->Luu, MatrixXd(dt * own->Luu)));
    EXPECT_FALSE(own->Lxx.isZero());
  }
}

TEST_F(PandaActions, CalcWithDiffEqualsCalcThenCalcDiff) {
  // The fused path takes its accelerations from the derivative passes (M^-1 (tau - b)) instead
  // of ABA: the same numbers to rounding, for a running and a terminal knot.
  for (const double dt : {0.01, 0.0}) {
    const IntegratedActionModelEuler<double> euler(makeDifferential(), dt);
    auto separate = euler.createData(), fused = euler.createData();
    for (int trial = 0; trial < 5; ++trial) {
      const VectorXd x = randomState(), u = test::randomVector(7, 5.0);
      euler.calc(*separate, x, u);
      euler.calcDiff(*separate, x, u);
      euler.calcWithDiff(*fused, x, u);
      EXPECT_EQ(fused->dense_jacobians, dt == 0.0) << dt;
      denseJacobians(*separate);
      denseJacobians(*fused);
      const auto near = [](const auto& a, const auto& b) { return (a - b).norm() <= 1e-11 * (1 + b.norm()); };
      EXPECT_NEAR(fused->cost, separate->cost, 1e-12 * (1 + std::abs(separate->cost))) << dt;
      EXPECT_TRUE(near(fused->xnext, separate->xnext)) << dt;
      EXPECT_TRUE(near(fused->Fx, separate->Fx)) << dt;
      EXPECT_TRUE(near(fused->Fu, separate->Fu)) << dt;
      EXPECT_TRUE(near(fused->Lx, separate->Lx)) << dt;
      EXPECT_TRUE(near(fused->Lu, separate->Lu)) << dt;
      EXPECT_TRUE(near(fused->Lxx, separate->Lxx)) << dt;
      EXPECT_TRUE(near(fused->Lxu, separate->Lxu)) << dt;
      EXPECT_TRUE(near(fused->Luu, separate->Luu)) << dt;
      EXPECT_EQ(fused->euler_dt, separate->euler_dt);
    }
  }
}

TEST_F(PandaActions, Rk4ModelDerivativesMatchFiniteDifferences) {
  const IntegratedActionModelRK4<double> rk4(makeDifferential(), 0.01);
  expectDiscreteDerivativesMatch(rk4, randomState(), test::randomVector(7, 5.0));
}

TEST_F(PandaActions, Rk4IsMoreAccurateThanEulerOverOneStep) {
  // Reference: 1000 RK4 substeps of 20 us. One 20 ms step of each integrator against it.
  const IntegratedActionModelRK4<double> fine(makeDifferential(), 2e-5);
  const IntegratedActionModelRK4<double> rk4(makeDifferential(), 0.02);
  const IntegratedActionModelEuler<double> euler(makeDifferential(), 0.02);
  auto fd = fine.createData(), rd = rk4.createData(), ed = euler.createData();
  const VectorXd x0 = randomState(), u = test::randomVector(7, 2.0);
  VectorXd x = x0;
  for (int i = 0; i < 1000; ++i) {
    fine.calc(*fd, x, u);
    x = fd->xnext;
  }
  rk4.calc(*rd, x0, u);
  euler.calc(*ed, x0, u);
  const double rk4_error = (rd->xnext - x).norm(), euler_error = (ed->xnext - x).norm();
  EXPECT_LT(rk4_error, 1e-3 * euler_error) << rk4_error << " vs " << euler_error;
}

TEST_F(PandaActions, TerminalModelKeepsTheStateAndIgnoresControls) {
  const IntegratedActionModelEuler<double> terminal(makeDifferential(), 0.0);
  auto d = terminal.createData();
  const VectorXd x = randomState();
  terminal.calc(*d, x, VectorXd::Zero(7));
  terminal.calcDiff(*d, x, VectorXd::Zero(7));
  EXPECT_TRUE(d->xnext.isApprox(x));
  EXPECT_TRUE(d->Fu.isZero());
  EXPECT_TRUE(d->Lu.isZero());
  // It evaluates the costs without the dynamics; the cost and its gradient are still exact.
  auto ddata = terminal.differential().createData();
  terminal.differential().calc(*ddata, x, VectorXd::Zero(7));
  EXPECT_NEAR(d->cost, ddata->cost, 1e-12 * (1 + ddata->cost));
  expectDiscreteDerivativesMatch(terminal, x, VectorXd::Zero(7));
  EXPECT_THROW(IntegratedActionModelEuler<double>(makeDifferential(), -0.01), InvalidArgument);
}

}  // namespace
}  // namespace poseservo::control
