#include <cmath>
#include <random>

#include <gtest/gtest.h>
#include <Eigen/Eigenvalues>

#include "poseservo/core/error.hpp"
#include "poseservo/robot/configuration.hpp"
#include "poseservo/robot/derivatives.hpp"
#include "poseservo/robot/dynamics.hpp"
#include "poseservo/robot/kinematics.hpp"
#include "support/robot_fixtures.hpp"

namespace poseservo::robot {
namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;

class TwoLinkArm : public ::testing::Test {
 protected:
  test::TwoLinkParameters p;
  Modeld model = [this] {
    Modeld m = buildModel(parseUrdfString(test::twoLinkUrdf(p), "two_link.urdf"));
    m.gravity = Eigen::Vector3d(0, -9.81, 0);
    return m;
  }();
  Datad data{model};
};

// The textbook closed form (e.g. Spong, Robot Modeling and Control, 7.4).
TEST_F(TwoLinkArm, MatchesTheClosedFormEquationsOfMotion) {
  const double g = 9.81;
  for (int trial = 0; trial < 10; ++trial) {
    const VectorXd q = test::randomVector(2, 1.5), v = test::randomVector(2), a = test::randomVector(2);
    const double c1 = std::cos(q(0)), c2 = std::cos(q(1)), s2 = std::sin(q(1)), c12 = std::cos(q(0) + q(1));
    MatrixXd M(2, 2);
    M(0, 0) =
        p.m1 * p.lc1 * p.lc1 + p.m2 * (p.l1 * p.l1 + p.lc2 * p.lc2 + 2 * p.l1 * p.lc2 * c2) + p.I1 + p.I2;
    M(0, 1) = M(1, 0) = p.m2 * (p.lc2 * p.lc2 + p.l1 * p.lc2 * c2) + p.I2;
    M(1, 1) = p.m2 * p.lc2 * p.lc2 + p.I2;
    const double h = -p.m2 * p.l1 * p.lc2 * s2;
    VectorXd b(2);
    b(0) =
        h * (2 * v(0) * v(1) + v(1) * v(1)) + (p.m1 * p.lc1 + p.m2 * p.l1) * g * c1 + p.m2 * p.lc2 * g * c12;
    b(1) = -h * v(0) * v(0) + p.m2 * p.lc2 * g * c12;
    EXPECT_TRUE(crba(model, data, q).isApprox(M, 1e-12));
    EXPECT_TRUE(nonLinearEffects(model, data, q, v).isApprox(b, 1e-12));
    EXPECT_TRUE(rnea(model, data, q, v, a).isApprox(M * a + b, 1e-12));
    EXPECT_TRUE(aba(model, data, q, v, M * a + b).isApprox(a, 1e-10));
  }
}

TEST_F(TwoLinkArm, EnergiesMatchTheClosedForm) {
  const VectorXd q = test::randomVector(2), v = test::randomVector(2);
  const double g = 9.81;
  const double y1 = p.lc1 * std::sin(q(0)), y2 = p.l1 * std::sin(q(0)) + p.lc2 * std::sin(q(0) + q(1));
  EXPECT_NEAR(potentialEnergy(model, data, q), g * (p.m1 * y1 + p.m2 * y2), 1e-12);
  EXPECT_NEAR(kineticEnergy(model, data, q, v), 0.5 * v.dot(crba(model, data, q) * v), 1e-14);
}

class PandaDynamics : public ::testing::Test {
 protected:
  Modeld model = [] {
    Modeld m = test::pandaModel();
    m.armature = VectorXd::Constant(7, 0.1);  // as in the servoing paper's controller
    return m;
  }();
  Datad data{model};
};

TEST_F(PandaDynamics, MassMatrixIsSymmetricPositiveDefiniteAndConsistent) {
  for (int trial = 0; trial < 20; ++trial) {
    const VectorXd q = randomConfiguration(model, test::robotRng());
    const VectorXd v = test::randomVector(7), a = test::randomVector(7);
    const MatrixXd M = crba(model, data, q);
    EXPECT_TRUE(M.isApprox(M.transpose(), 1e-14));
    EXPECT_GT(Eigen::SelfAdjointEigenSolver<MatrixXd>(M).eigenvalues().minCoeff(), 0.0);
    const VectorXd b = nonLinearEffects(model, data, q, v);
    EXPECT_TRUE(rnea(model, data, q, v, a).isApprox(M * a + b, 1e-12));  // M a + b = tau
    const VectorXd tau = M * a + b;
    EXPECT_TRUE(aba(model, data, q, v, tau).isApprox(a, 1e-9));  // ABA(q, v, RNEA(q, v, a)) = a
    EXPECT_TRUE((computeMinverse(model, data, q) * M).isApprox(MatrixXd::Identity(7, 7), 1e-10));
  }
}

// The fingers are two prismatic joints on one parent: the branches and the prismatic cases of
// the recursions, which the 7-DoF arm never reaches.
TEST(PandaWithFingersDynamics, RneaCrbaAndAbaAgreeOnPrismaticBranches) {
  Modeld model = test::pandaModel(true);
  ASSERT_EQ(model.nv, 9);
  model.armature = VectorXd::Constant(9, 0.1);
  Datad data(model);
  for (int trial = 0; trial < 20; ++trial) {
    const VectorXd q = randomConfiguration(model, test::robotRng());
    const VectorXd v = test::randomVector(9), a = test::randomVector(9);
    const MatrixXd M = crba(model, data, q);
    EXPECT_TRUE(M.isApprox(M.transpose(), 1e-14));
    EXPECT_NEAR(M(7, 8), 0.0, 1e-15);  // neither finger supports the other
    const VectorXd b = nonLinearEffects(model, data, q, v);
    const VectorXd tau = rnea(model, data, q, v, a);
    EXPECT_TRUE(tau.isApprox(M * a + b, 1e-12));
    EXPECT_TRUE(aba(model, data, q, v, tau).isApprox(a, 1e-9));
  }
}

// A prismatic root joint carrying two revolute links (tilted axes, off-axis inertias): CRBA
// forms the forces that reach a root joint only along its axis, here the slider's, so M is
// checked column by column against RNEA (M e_i = rnea(q, 0, e_i) - rnea(q, 0, 0)).
TEST(SliderArmDynamics, CrbaMatchesRneaColumnsBelowAPrismaticRoot) {
  const std::string urdf =
      "<robot name=\"slider_arm\"><link name=\"base\"/>"
      "<link name=\"carriage\"><inertial><origin xyz=\"0.05 0.02 0\"/><mass value=\"2.0\"/>"
      "<inertia ixx=\"0.02\" ixy=\"0.001\" ixz=\"0\" iyy=\"0.03\" iyz=\"0\" izz=\"0.04\"/></inertial></link>"
      "<link name=\"upper\"><inertial><origin xyz=\"0.2 0 0.05\"/><mass value=\"1.1\"/>"
      "<inertia ixx=\"0.01\" ixy=\"0\" ixz=\"0.002\" iyy=\"0.02\" iyz=\"0\" izz=\"0.02\"/></inertial></link>"
      "<link name=\"fore\"><inertial><origin xyz=\"0.15 0.03 0\"/><mass value=\"0.7\"/>"
      "<inertia ixx=\"0.004\" ixy=\"0\" ixz=\"0\" iyy=\"0.006\" iyz=\"0.001\" "
      "izz=\"0.007\"/></inertial></link>"
      "<joint name=\"slide\" type=\"prismatic\"><parent link=\"base\"/><child link=\"carriage\"/>"
      "<axis xyz=\"0.6 0 0.8\"/><limit lower=\"-1\" upper=\"1\" effort=\"100\" velocity=\"1\"/></joint>"
      "<joint name=\"shoulder\" type=\"revolute\"><parent link=\"carriage\"/><child link=\"upper\"/>"
      "<origin xyz=\"0.1 0 0.2\" rpy=\"0.3 0 0\"/><axis xyz=\"0 1 0\"/>"
      "<limit lower=\"-3\" upper=\"3\" effort=\"50\" velocity=\"2\"/></joint>"
      "<joint name=\"elbow\" type=\"revolute\"><parent link=\"upper\"/><child link=\"fore\"/>"
      "<origin xyz=\"0.4 0 0\" rpy=\"0 0.2 0.1\"/><axis xyz=\"0 0 1\"/>"
      "<limit lower=\"-3\" upper=\"3\" effort=\"50\" velocity=\"2\"/></joint></robot>";
  Modeld model = buildModel(parseUrdfString(urdf, "slider_arm.urdf"));
  ASSERT_EQ(model.nv, 3);
  ASSERT_EQ(model.joint_types[1], JointType::prismatic);
  model.armature = Eigen::Vector3d(0.1, 0.2, 0.3);
  Datad data(model);
  const VectorXd zero = VectorXd::Zero(3);
  for (int trial = 0; trial < 5; ++trial) {
    const VectorXd q = randomConfiguration(model, test::robotRng());
    const MatrixXd M = crba(model, data, q);
    const VectorXd b = rnea(model, data, q, zero, zero);
    for (int i = 0; i < 3; ++i) {
      const VectorXd column = rnea(model, data, q, zero, VectorXd::Unit(3, i)) - b;
      EXPECT_LT((M.col(i) - column).norm(), 1e-12 * (1 + column.norm())) << "column " << i;
    }
  }
}

TEST_F(PandaDynamics, GravityIsTheGradientOfPotentialEnergy) {
  const double h = 1e-6;
  for (int trial = 0; trial < 5; ++trial) {
    const VectorXd q = randomConfiguration(model, test::robotRng());
    VectorXd grad(7);
    for (int i = 0; i < 7; ++i) {
      VectorXd qp = q, qm = q;
      qp(i) += h;
      qm(i) -= h;
      grad(i) = (potentialEnergy(model, data, qp) - potentialEnergy(model, data, qm)) / (2 * h);
    }
    EXPECT_TRUE(computeGeneralizedGravity(model, data, q).isApprox(grad, 1e-7));
  }
}

// Hand values at q = 0, where the arm stands upright: joints 1, 3 and 5 are vertical (no gravity
// torque), joint 2 turns about world +y through the shoulder. Rotating about +y lowers a point
// at world x by x per radian, so g_2 = dV/dq_2 = -g * sum(m_i x_i) over everything above joint 2.
// The world x of each centre of mass follows from the link orientations at zero (link2 =
// Rx(-pi/2), link3 = I, link4 = Rx(pi/2), link5 = I, link6 = Rx(pi/2), link7 = Rx(pi), all of
// which keep x) and the joint origins along x (+0.0825 at joint 4, -0.0825 at joint 5, +0.088
// at joint 7); the hand is turned by -pi/4 about the flange z.
TEST_F(PandaDynamics, GravityAtZeroMatchesHandComputation) {
  const VectorXd g = computeGeneralizedGravity(model, data, VectorXd::Zero(7));
  EXPECT_NEAR(g(0), 0.0, 1e-12);
  EXPECT_NEAR(g(2), 0.0, 1e-12);
  EXPECT_NEAR(g(4), 0.0, 1e-12);
  const double c45 = std::cos(3.14159265358979323846 / 4);
  const double moment = 0.646926 * -0.003141             // link2
                        + 3.228604 * 0.027518            // link3
                        + 3.587895 * (0.0825 - 0.05317)  // link4
                        + 1.225946 * -0.011953           // link5
                        + 1.666555 * 0.060149            // link6
                        + 0.735522 * (0.088 + 0.010517)  // link7
                        + 0.73 * (0.088 - 0.01 * c45)    // hand: com x -0.01 along the hand x axis
                        + 0.03 * 0.088;                  // fingers: symmetric about the hand axis
  EXPECT_NEAR(g(1), -9.81 * moment, 1e-9);
}

TEST_F(PandaDynamics, PassiveArmConservesEnergyUnderRk4) {
  Modeld passive = model;
  Datad d(passive);
  VectorXd q = neutralConfiguration(passive);
  q(1) = 0.3;
  q(3) = -1.5;
  VectorXd v = VectorXd::Zero(7);
  const VectorXd zero = VectorXd::Zero(7);
  auto energy = [&] { return kineticEnergy(passive, d, q, v) + potentialEnergy(passive, d, q); };
  auto accel = [&](const VectorXd& qq, const VectorXd& vv) {
    return VectorXd(aba(passive, d, qq, vv, zero));
  };
  const double e0 = energy();
  const double dt = 1e-3;
  double max_drift = 0;
  for (int step = 0; step < 1000; ++step) {  // 1 s of free fall
    const VectorXd k1v = accel(q, v), k1q = v;
    const VectorXd k2v = accel(q + 0.5 * dt * k1q, v + 0.5 * dt * k1v), k2q = v + 0.5 * dt * k1v;
    const VectorXd k3v = accel(q + 0.5 * dt * k2q, v + 0.5 * dt * k2v), k3q = v + 0.5 * dt * k2v;
    const VectorXd k4v = accel(q + dt * k3q, v + dt * k3v), k4q = v + dt * k3v;
    q += dt / 6 * (k1q + 2 * k2q + 2 * k3q + k4q);
    v += dt / 6 * (k1v + 2 * k2v + 2 * k3v + k4v);
    max_drift = std::max(max_drift, std::abs(energy() - e0));
  }
  EXPECT_GT(v.norm(), 1.0);           // it really moved
  EXPECT_LT(max_drift, 1e-6 * 50.0);  // ~50 J of potential energy exchanged
}

// Every algorithm checks its arguments' sizes against the model at entry, naming itself, the
// argument and both sizes (as Pinocchio does), and a Data made for another model.
TEST(RobotArgumentChecks, WrongSizesAreRejectedWithTheirNames) {
  const Modeld panda = test::pandaModel();
  Datad data(panda);
  const Eigen::VectorXd q = Eigen::VectorXd::Zero(7), v = Eigen::VectorXd::Zero(7),
                        short3 = Eigen::VectorXd::Zero(3);
  auto message = [](auto&& body) -> std::string {
    try {
      body();
    } catch (const InvalidArgument& e) {
      return e.what();
    }
    return "no error";
  };
  EXPECT_EQ(message([&] { rnea(panda, data, q, v, short3); }), "rnea: a has size 3, the model needs 7");
  EXPECT_EQ(message([&] { aba(panda, data, short3, v, v); }), "aba: q has size 3, the model needs 7");
  EXPECT_EQ(message([&] { crba(panda, data, short3); }), "crba: q has size 3, the model needs 7");
  EXPECT_EQ(message([&] { computeGeneralizedGravity(panda, data, short3); }),
            "computeGeneralizedGravity: q has size 3, the model needs 7");
  EXPECT_EQ(message([&] { computeABADerivatives(panda, data, q, short3, v); }),
            "computeABADerivatives: v has size 3, the model needs 7");
  EXPECT_EQ(message([&] { computeRNEADerivatives(panda, data, q, v, short3); }),
            "computeRNEADerivatives: a has size 3, the model needs 7");
  EXPECT_EQ(message([&] { forwardKinematics(panda, data, short3); }),
            "forwardKinematics: q has size 3, the model needs 7");
  EXPECT_NE(message([&] { updateFramePlacement(panda, data, 10000); }).find("frame_id"), std::string::npos);
  Eigen::Matrix<double, 6, Eigen::Dynamic> J(6, 3);
  EXPECT_NE(message([&] { frameJacobian(panda, data, 1, ReferenceFrame::local, J); }).find("J (columns)"),
            std::string::npos);
  const Modeld two = buildModel(parseUrdfString(test::twoLinkUrdf(), "two_link.urdf"));
  Datad other(two);
  EXPECT_NE(message([&] { computeGeneralizedGravity(panda, other, q); }).find("data (joints)"),
            std::string::npos);
  // The right sizes pass.
  EXPECT_EQ(message([&] { aba(panda, data, q, v, v); }), "no error");
}

}  // namespace
}  // namespace poseservo::robot
