#include <gtest/gtest.h>

#include "poseservo/robot/configuration.hpp"
#include "poseservo/robot/derivatives.hpp"
#include "support/robot_fixtures.hpp"

namespace poseservo::robot {
namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;

/// Central differences of f on the configuration manifold (q (+) h e_i) and in v / tau.
template <class F>
MatrixXd centralDifference(const Modeld& model, const VectorXd& x, bool on_configuration, F&& f,
                           double h = 1e-6) {
  const VectorXd f0 = f(x);
  MatrixXd J(f0.size(), x.size());
  for (int i = 0; i < x.size(); ++i) {
    const VectorXd step = h * VectorXd::Unit(x.size(), i);
    const VectorXd plus = on_configuration ? integrate(model, x, step) : VectorXd(x + step);
    const VectorXd minus = on_configuration ? integrate(model, x, VectorXd(-step)) : VectorXd(x - step);
    J.col(i) = (f(plus) - f(minus)) / (2 * h);
  }
  return J;
}

struct Case {
  const char* name;
  Modeld model;
};

std::vector<Case> cases() {
  Modeld panda = test::pandaModel();
  panda.armature = VectorXd::Constant(7, 0.1);
  Modeld two_link = buildModel(parseUrdfString(test::twoLinkUrdf(), "two_link.urdf"));
  two_link.gravity = Eigen::Vector3d(0.3, -9.81, 1.2);  // off-plane gravity exercises all terms
  return {
      {"panda", panda}, {"panda_with_fingers (branched)", test::pandaModel(true)}, {"two_link", two_link}};
}

TEST(Derivatives, RneaMatchesFiniteDifferences) {
  for (const auto& [name, model] : cases()) {
    Datad data(model), fd_data(model);
    for (int trial = 0; trial < 5; ++trial) {
      const VectorXd q = randomConfiguration(model, test::robotRng());
      const VectorXd v = test::randomVector(model.nv), a = test::randomVector(model.nv);
      computeRNEADerivatives(model, data, q, v, a);
      EXPECT_TRUE(data.tau.isApprox(rnea(model, fd_data, q, v, a), 1e-12)) << name;
      const MatrixXd dq = centralDifference(
          model, q, true, [&](const VectorXd& x) { return VectorXd(rnea(model, fd_data, x, v, a)); });
      const MatrixXd dv = centralDifference(
          model, v, false, [&](const VectorXd& x) { return VectorXd(rnea(model, fd_data, q, x, a)); });
      const double scale = 1 + dq.norm();
      EXPECT_LT((data.dtau_dq - dq).norm(), 1e-6 * scale) << name << "\n" << data.dtau_dq << "\n\n" << dq;
      EXPECT_LT((data.dtau_dv - dv).norm(), 1e-6 * (1 + dv.norm())) << name << "\n"
                                                                    << data.dtau_dv << "\n\n"
                                                                    << dv;
    }
  }
}

TEST(Derivatives, AbaMatchesFiniteDifferences) {
  for (const auto& [name, model] : cases()) {
    Datad data(model), fd_data(model);
    for (int trial = 0; trial < 5; ++trial) {
      const VectorXd q = randomConfiguration(model, test::robotRng());
      const VectorXd v = test::randomVector(model.nv), tau = test::randomVector(model.nv, 5.0);
      computeABADerivatives(model, data, q, v, tau);
      EXPECT_TRUE(data.ddq.isApprox(aba(model, fd_data, q, v, tau), 1e-10)) << name;
      const auto forward = [&](const VectorXd& qq, const VectorXd& vv, const VectorXd& tt) {
        return VectorXd(aba(model, fd_data, qq, vv, tt));
      };
      const MatrixXd dq =
          centralDifference(model, q, true, [&](const VectorXd& x) { return forward(x, v, tau); });
      const MatrixXd dv =
          centralDifference(model, v, false, [&](const VectorXd& x) { return forward(q, x, tau); });
      const MatrixXd dtau =
          centralDifference(model, tau, false, [&](const VectorXd& x) { return forward(q, v, x); });
      EXPECT_LT((data.ddq_dq - dq).norm(), 1e-6 * (1 + dq.norm())) << name;
      EXPECT_LT((data.ddq_dv - dv).norm(), 1e-6 * (1 + dv.norm())) << name;
      EXPECT_LT((data.Minv - dtau).norm(), 1e-6 * (1 + dtau.norm())) << name;
    }
  }
}

TEST(Derivatives, AbaDerivativesWithoutAbaEqualThoseAtAbasAccelerations) {
  // computeABADerivatives gets ddq = M^-1 (tau - b) from the derivative passes at a = 0 and
  // moves them to a = ddq; computeABADerivativesAt runs them at ABA's ddq directly.
  for (const auto& [name, model] : cases()) {
    Datad fused(model), at(model);
    for (int trial = 0; trial < 5; ++trial) {
      const VectorXd q = randomConfiguration(model, test::robotRng());
      const VectorXd v = test::randomVector(model.nv), tau = test::randomVector(model.nv, 5.0);
      computeABADerivatives(model, fused, q, v, tau);
      const VectorXd ddq = aba(model, at, q, v, tau);
      computeABADerivativesAt(model, at, q, v, ddq);
      const auto near = [](const auto& a, const auto& b) { return (a - b).norm() <= 1e-11 * (1 + b.norm()); };
      EXPECT_TRUE(near(fused.ddq, ddq)) << name;
      EXPECT_TRUE(near(fused.tau, tau)) << name;
      EXPECT_TRUE(near(fused.dtau_dq, at.dtau_dq)) << name;
      EXPECT_TRUE(near(fused.dtau_dv, at.dtau_dv)) << name;
      EXPECT_TRUE(near(fused.ddq_dq, at.ddq_dq)) << name;
      EXPECT_TRUE(near(fused.ddq_dv, at.ddq_dv)) << name;
      EXPECT_TRUE(near(fused.Minv, at.Minv)) << name;
      EXPECT_TRUE(near(fused.M, at.M)) << name;
    }
  }
}

TEST(Derivatives, GravityMatchesRneaAndFiniteDifferences) {
  for (const auto& [name, model] : cases()) {
    Datad data(model), fd_data(model);
    const VectorXd zero = VectorXd::Zero(model.nv);
    for (int trial = 0; trial < 5; ++trial) {
      const VectorXd q = randomConfiguration(model, test::robotRng());
      computeGeneralizedGravityDerivatives(model, data, q);
      const VectorXd g_rnea = rnea(model, fd_data, q, zero, zero);
      EXPECT_LT((data.g - g_rnea).norm(), 1e-12 * (1 + g_rnea.norm())) << name;
      const MatrixXd dq = centralDifference(model, q, true, [&](const VectorXd& x) {
        return VectorXd(computeGeneralizedGravity(model, fd_data, x));
      });
      EXPECT_LT((data.dg_dq - dq).norm(), 1e-6 * (1 + dq.norm())) << name << "\n"
                                                                  << data.dg_dq << "\n\n"
                                                                  << dq;
      EXPECT_LT((data.dg_dq - data.dg_dq.transpose()).norm(), 1e-12 * (1 + dq.norm())) << name;  // a Hessian
      computeRNEADerivatives(model, fd_data, q, zero, zero);
      EXPECT_LT((data.dg_dq - fd_data.dtau_dq).norm(), 1e-10 * (1 + dq.norm())) << name;
    }
  }
}

TEST(Derivatives, ShortcutsFromEarlierPassesEqualTheFullComputations) {
  // Gravity derivatives from the subtree sums a computeGeneralizedGravity left, and the joint
  // Jacobians from the axes the ABA derivatives left, against their stand-alone computations.
  for (const auto& [name, model] : cases()) {
    Datad data(model), reference(model);
    for (int trial = 0; trial < 3; ++trial) {
      const VectorXd q = randomConfiguration(model, test::robotRng());
      const VectorXd v = test::randomVector(model.nv), tau = test::randomVector(model.nv, 5.0);
      forwardKinematics(model, data, q);
      computeGeneralizedGravity(model, data);
      data.dg_dq.setConstant(7.0);  // must be overwritten
      computeGeneralizedGravityDerivativesFromGravity(model, data);
      computeGeneralizedGravityDerivatives(model, reference, q);
      EXPECT_EQ(data.dg_dq, reference.dg_dq) << name;

      computeABADerivatives(model, data, q, v, tau);
      data.J.setConstant(7.0);
      jointJacobiansFromDerivatives(model, data);
      computeJointJacobians(model, reference, q);
      EXPECT_LT((data.J - reference.J).norm(), 1e-14 * (1 + reference.J.norm())) << name;
    }
  }
}

TEST(Derivatives, RneaDerivativeInAccelerationIsTheMassMatrix) {
  // On every model (the branched one has zeros between the fingers): CRBA's M, the derivative
  // passes' M and d tau / d a by differences.
  for (const auto& [name, model] : cases()) {
    Datad data(model), derivatives(model);
    const VectorXd q = randomConfiguration(model, test::robotRng()), v = test::randomVector(model.nv);
    const MatrixXd da =
        centralDifference(model, VectorXd(VectorXd::Zero(model.nv)), false,
                          [&](const VectorXd& a) { return VectorXd(rnea(model, data, q, v, a)); });
    const MatrixXd M = crba(model, data, q);
    EXPECT_TRUE(M.isApprox(da, 1e-8)) << name;
    computeRNEADerivatives(model, derivatives, q, v, VectorXd(VectorXd::Zero(model.nv)));
    EXPECT_LT((derivatives.M - M).norm(), 1e-12 * M.norm()) << name;
  }
}

}  // namespace
}  // namespace poseservo::robot
